"""Real runs for the log tests: a short pursuit episode stepped by sim/, with MAVLink traffic packed by pymavlink."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

from logs.metadata import run_metadata
from logs.runlog import RunLog
from sim.config import ScenarioConfig
from sim.observe import observe
from sim.policy import steer
from sim.scenario import sample_worlds
from sim.step import step

SYSIDS = (2, 3)


def chase(world, cfg):
    """Pursuers head for the enemy, the enemy heads for the PA, all at full speed."""
    to_enemy = world.pos_m[:, -1:, :] - world.pos_m
    heading = np.arctan2(to_enemy[..., 1], to_enemy[..., 0])
    to_pa = world.pa_center_m[:, None, :] - world.pos_m
    heading[:, -1] = np.arctan2(to_pa[:, -1, 1], to_pa[:, -1, 0])
    return steer(world, cfg, heading, np.full(world.speed_m_s.shape, 100.0))


def mavlink_frames(sysid: int, k: int) -> tuple[bytes, bytes]:
    """(a frame from the vehicle, a frame to it) for step k."""
    vehicle = mav.MAVLink(None, srcSystem=sysid, srcComponent=1)
    vehicle.seq = k % 256
    hb = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_FIXED_WING, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4, 3)
    gcs = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    gcs.seq = k % 256
    sp = mav.MAVLink_set_position_target_local_ned_message(k, sysid, 1, mav.MAV_FRAME_LOCAL_NED, 0b0000111111000111,
                                                           0, 0, 0, 1.5, -0.5, 0, 0, 0, 0, 0.3, 0)
    return hb.pack(vehicle), sp.pack(gcs)


def write_demo_run(path: Path, steps: int = 200, seed: int = 3, flush_interval_s: float = 1.0,
                   rerun_sink=None, forever: bool = False) -> ScenarioConfig:
    cfg = ScenarioConfig()
    world = sample_worlds(cfg, np.random.default_rng(seed), 2)
    log = RunLog.open(path, run_metadata("test", cfg, seed=seed, policy="tests.logs.runs:chase"), cfg=cfg,
                      flush_interval_s=flush_interval_s, rerun_sink=rerun_sink)
    log.log_world(world, cfg)
    k = 0
    while forever or k < steps:
        actions = chase(world, cfg)
        obs = observe(world, cfg)
        world, result = step(world, actions, cfg)
        log.log_world(world, cfg, obs=obs, actions=actions, rewards=result.rewards)
        for sysid in SYSIDS:
            up, down = mavlink_frames(sysid, k)
            log.log_mavlink(up, "from_vehicle", sysid)
            log.log_telemetry(sysid, "HEARTBEAT", {"type": 1, "base_mode": 0, "custom_mode": 4}, time_s=k * cfg.dt_s)
            log.log_mavlink(down, "to_vehicle", sysid)
            log.log_setpoint(sysid, "SET_POSITION_TARGET_LOCAL_NED", {"vn_m_s": 1.5, "ve_m_s": -0.5, "yaw_rate_rad_s": 0.3},
                             time_s=k * cfg.dt_s)
        if k == 5:
            log.log_link_event(SYSIDS[0], "lost", "no HEARTBEAT for 1.5 s", time_s=k * cfg.dt_s)
            log.log_link_event(SYSIDS[0], "recovered", "", time_s=k * cfg.dt_s)
        if k % 20 == 0:
            g = k // 20
            log.log_metrics({"generation": g, "fitness": [g * 0.5, g * 1.0, g * 2.0], "elite": 2,
                             "success_rate": min(1.0, 0.1 * g), "losses": {"qf1": 1.0 / (g + 1)}})
        if forever:
            time.sleep(0.002)
        k += 1
    log.log_eval("scripted vs chase", [{"scenario": "n_nfz=6", "success": 0.8, "episodes": 20},
                                       {"scenario": "n_nfz=0", "success": 0.9, "episodes": 20}])
    log.close()
    return cfg

"""A policy's action -> SET_POSITION_TARGET_LOCAL_NED, in one of two modes.

- `velocity` (mask 0x09C7, LOCAL_NED): integrate the action over the control period from the vehicle's reported
  state with eq. 2's limits (v' = clip(v + a T, v_min, v_max), heading' = heading + rate T) and send velocity +
  yaw. The most portable form (MAVSDK's offboard velocity does the same); with T = the world step, a point-mass
  vehicle that applies it over one step reproduces the action.
- `acceleration` (mask 0x043F, BODY_NED): forward acceleration a and yaw rate (NED, clockwise: -rate).
Actions are clipped to the scenario's limits first, as `sim.step` clips them. Frames through `sim.frames` only.
"""

from __future__ import annotations

import enum

import numpy as np

from bridge.vehicle import Sample
from bridge.wire import AUTOPILOT_COMPID, mavlink as M
from sim import frames
from sim.config import ScenarioConfig
from sim.mavlink.masks import MASK_ACCEL_YAW_RATE, MASK_VELOCITY_YAW


class SetpointMode(enum.Enum):
    VELOCITY = "velocity"
    ACCELERATION = "acceleration"


def clip_action(action, cfg: ScenarioConfig) -> tuple[float, float]:
    accel = min(max(float(action[0]), -cfg.accel_max_m_s2), cfg.accel_max_m_s2)
    rate = min(max(float(action[1]), -cfg.heading_rate_max_rad_s), cfg.heading_rate_max_rad_s)
    return accel, rate


def velocity_target(action, sample: Sample, cfg: ScenarioConfig, period_s: float) -> dict[str, float]:
    accel, rate = clip_action(action, cfg)
    speed = min(max(sample.speed_m_s + accel * period_s, cfg.pursuer_speed_min_m_s), cfg.pursuer_speed_max_m_s)
    heading = float(frames.yaw_ned_to_heading_enu(sample.yaw_ned_rad)) + rate * period_s
    vel_ned = frames.enu_to_ned(frames.velocity_enu(speed, heading))
    return {"vn_m_s": float(vel_ned[0]), "ve_m_s": float(vel_ned[1]),
            "yaw_ned_rad": float(frames.heading_enu_to_yaw_ned(heading))}


def acceleration_target(action, cfg: ScenarioConfig) -> dict[str, float]:
    accel, rate = clip_action(action, cfg)
    return {"afx_body_m_s2": accel, "afy_body_m_s2": 0.0, "yaw_rate_ned_rad_s": float(frames.rate_enu_to_ned(rate))}


def hold_target(sample: Sample | None) -> dict[str, float]:
    """Keep the current velocity and yaw (PX4 needs setpoints streaming before OFFBOARD)."""
    if sample is None:
        return {"vn_m_s": 0.0, "ve_m_s": 0.0, "yaw_ned_rad": 0.0}
    return {"vn_m_s": sample.vel_ned_m_s[0], "ve_m_s": sample.vel_ned_m_s[1], "yaw_ned_rad": sample.yaw_ned_rad}


def message(target: dict[str, float], sysid: int, time_ms: int):
    """The SET_POSITION_TARGET_LOCAL_NED of a target from `velocity_target`, `hold_target` or
    `acceleration_target`."""
    if "afx_body_m_s2" in target:
        return M.MAVLink_set_position_target_local_ned_message(
            time_ms & 0xFFFFFFFF, sysid, AUTOPILOT_COMPID, M.MAV_FRAME_BODY_NED, MASK_ACCEL_YAW_RATE, 0, 0, 0,
            0, 0, 0, target["afx_body_m_s2"], target["afy_body_m_s2"], 0, 0, target["yaw_rate_ned_rad_s"])
    return M.MAVLink_set_position_target_local_ned_message(
        time_ms & 0xFFFFFFFF, sysid, AUTOPILOT_COMPID, M.MAV_FRAME_LOCAL_NED, MASK_VELOCITY_YAW, 0, 0, 0,
        target["vn_m_s"], target["ve_m_s"], 0, 0, 0, 0, target["yaw_ned_rad"], 0)


def target_for(mode: SetpointMode, action, sample: Sample, cfg: ScenarioConfig, period_s: float) -> dict[str, float]:
    if mode is SetpointMode.VELOCITY:
        return velocity_target(action, sample, cfg, period_s)
    return acceleration_target(action, cfg)


def check_actions(actions, shape: tuple[int, ...]) -> np.ndarray:
    actions = np.asarray(actions, dtype=np.float64)
    if actions.shape != shape:
        raise ValueError(f"the policy returned actions of shape {actions.shape}, expected {shape} "
                         f"(worlds, agents, [accel m/s^2, heading rate rad/s])")
    return actions

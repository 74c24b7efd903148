"""Observations (sec. 4.1, eq. 13-22): 16 values per UAV, defined once.

Pursuer i: [x, y, v, alpha, d_i, beta_i, d_1, beta_1, ..., d_5, beta_5]; (d_i, beta_i) to its rendezvous slot on the
encirclement circle (`sim.encircle`). Enemy: the same with (d_PA, beta_PA) to the PA centre. The 5 pairs are the
radar tracks (`sim.sensing.radar`), nearest first, zeros where fewer. beta = alpha - phi, wrapped to [-pi, pi).

Normalisation (not in the paper; the project's choice, version `OBS_VERSION`):
    x / W, y / H, v / (the UAV's own maximum speed), alpha / pi, d_i / (battlefield diagonal), beta / pi,
    d_k / radar_range_m, beta_k / pi.
UAVs that are not alive observe all zeros.
"""

from __future__ import annotations

import numpy as np

from sim.config import ScenarioConfig
from sim.encircle import rendezvous_points
from sim.frames import wrap_pi
from sim.geometry import Geometry, geometry
from sim.sensing import N_TRACK_SLOTS, radar
from sim.world import World, speed_limits

OBS_VERSION = 1
OBS_FIELDS: tuple[str, ...] = ("x", "y", "speed", "heading", "goal_dist", "goal_bearing") + tuple(
    f"track{k}_{part}" for k in range(N_TRACK_SLOTS) for part in ("dist", "bearing"))
OBS_DIM = len(OBS_FIELDS)
ACTION_FIELDS: tuple[str, ...] = ("accel_m_s2", "heading_rate_rad_s")
ACTION_DIM = len(ACTION_FIELDS)
SLICE = {name: i for i, name in enumerate(OBS_FIELDS)}


def observation_spec(cfg: ScenarioConfig) -> dict:
    """What a policy trained on these observations depends on; checkpoints store it and compare on load."""
    return {
        "version": OBS_VERSION,
        "fields": list(OBS_FIELDS),
        "actions": list(ACTION_FIELDS),
        "scale": {
            "width_m": cfg.width_m, "height_m": cfg.height_m, "radar_range_m": cfg.radar_range_m,
            "pursuer_speed_max_m_s": cfg.pursuer_speed_max_m_s,
        },
        "action_limits": {"accel_max_m_s2": cfg.accel_max_m_s2, "heading_rate_max_rad_s": cfg.heading_rate_max_rad_s},
    }


def goals(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """[B, A, 2] ENU goal point of each UAV: pursuers their rendezvous slot, the enemy the PA centre."""
    goal = np.empty_like(world.pos_m)
    goal[:, :-1] = rendezvous_points(world, cfg)
    goal[:, -1] = world.pa_center_m
    return goal


def observe(world: World, cfg: ScenarioConfig, geom: Geometry | None = None) -> np.ndarray:
    """[B, A, 16] float32 normalised observations of every UAV."""
    geom = geometry(world) if geom is None else geom
    tracks = radar(world, geom, cfg)
    goal = goals(world, cfg) - world.pos_m
    goal_dist = np.hypot(goal[..., 0], goal[..., 1])
    goal_beta = wrap_pi(world.heading_rad - np.arctan2(goal[..., 1], goal[..., 0]))
    _, v_max = speed_limits(cfg, world.n_agents)
    B, A = world.speed_m_s.shape
    obs = np.empty((B, A, OBS_DIM), dtype=np.float32)
    obs[..., 0] = world.pos_m[..., 0] / cfg.width_m
    obs[..., 1] = world.pos_m[..., 1] / cfg.height_m
    obs[..., 2] = world.speed_m_s / v_max
    obs[..., 3] = world.heading_rad / np.pi
    obs[..., 4] = goal_dist / cfg.diagonal_m
    obs[..., 5] = goal_beta / np.pi
    obs[..., 6::2] = tracks.dist_m / cfg.radar_range_m
    obs[..., 7::2] = tracks.bearing_rad / np.pi
    obs *= world.alive[..., None]
    return obs

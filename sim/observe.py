"""Observations (sec. 4.1, eq. 13-22): the paper's 16 values per UAV, then 10 project-choice extras (`OBS_DIM` in
all), defined once.

Pursuer i: [x, y, v, alpha, d_i, beta_i, d_1, beta_1, ..., d_5, beta_5]; (d_i, beta_i) to its rendezvous slot on the
encirclement circle (`sim.encircle`). Enemy: the same with (d_PA, beta_PA) to the PA centre. The 5 pairs are the
radar tracks (`sim.sensing.radar`), nearest first, zeros where fewer. beta = alpha - phi, wrapped to [-pi, pi).

Normalisation (not in the paper; the project's choice, version `OBS_VERSION`):
    x / W, y / H, v / (the UAV's own maximum speed), alpha / pi, d_i / (battlefield diagonal), beta / pi,
    d_k / radar_range_m, beta_k / pi.
UAVs that are not alive observe all zeros.

Version 2 appends 8 values that are not in the paper (project choice): the paper's pursuer sees the enemy only
through its encirclement slot and unlabelled radar tracks, and nothing of the PA it defends, so a learned policy
could neither guard the PA nor tell the enemy's speed and course. Appended, after the paper's 16:
    pa_dist / diagonal, pa_bearing / pi            the PA centre (for the enemy: the same as its goal)
    target_dist / diagonal, target_bearing / pi    pursuers: the enemy; the enemy: its nearest alive pursuer
    target_course / pi                             the target's heading minus the bearing from this UAV to it,
                                                   wrapped (0: flying straight away, +-1: straight at this UAV)
    target_speed / (this UAV's own maximum speed)  so a pursuer reads the speed ratio off the enemy
    post_dist / diagonal, post_bearing / pi        pursuers: their guard post (`sim.guard`); the enemy: zeros
Version 3 appends 2 more (project choice): the nearest NFZ edge, all round (NFZs are on the mission map, so
not limited to the radar fan, whose unlabelled tracks do not say which is an NFZ):
    nfz_dist / radar_range_m (clipped to 1), nfz_bearing / pi     (1, 0) when there is no NFZ
Measured reason: a cloned policy without them lost 0.5 pursuers per episode to NFZ collisions (docs/RESULTS.md).
Version 4: the same 26 fields; the guard posts behind `post_dist` / `post_bearing` are laid out by spacing, with
one post on the enemy's line (`sim.guard`), so a version-3 policy reads them wrong and is refused.
The first 16 values are unchanged, so `obs[..., :PAPER_OBS_DIM]` is the paper's observation.
"""

from __future__ import annotations

import functools

import numpy as np

from sim.config import ScenarioConfig
from sim.encircle import rendezvous_points
from sim.geometry import Geometry, geometry, wrap_pi_fast
from sim.guard import guard_posts
from sim.sensing import N_TRACK_SLOTS, radar
from sim.world import World, speed_limits

OBS_VERSION = 4
PAPER_FIELDS: tuple[str, ...] = ("x", "y", "speed", "heading", "goal_dist", "goal_bearing") + tuple(
    f"track{k}_{part}" for k in range(N_TRACK_SLOTS) for part in ("dist", "bearing"))
EXTRA_FIELDS: tuple[str, ...] = ("pa_dist", "pa_bearing", "target_dist", "target_bearing", "target_course",
                                 "target_speed", "post_dist", "post_bearing", "nfz_dist", "nfz_bearing")
OBS_FIELDS: tuple[str, ...] = PAPER_FIELDS + EXTRA_FIELDS
PAPER_OBS_DIM = len(PAPER_FIELDS)
OBS_DIM = len(OBS_FIELDS)
ACTION_FIELDS: tuple[str, ...] = ("accel_m_s2", "heading_rate_rad_s")
ACTION_DIM = len(ACTION_FIELDS)
SLICE = {name: i for i, name in enumerate(OBS_FIELDS)}


GOAL_FIELDS_DEFAULT = "ring"   # the paper's goal fields: each pursuer's encirclement slot (`sim.encircle`)


def observation_spec(cfg: ScenarioConfig, goal: str = GOAL_FIELDS_DEFAULT) -> dict:
    """What a policy trained on these observations depends on; checkpoints store it and compare on load.
    `goal` names what a pursuer's goal fields (goal_dist, goal_bearing) point at when it is not the paper's
    encirclement slot (`observe`'s `goal_m`; the names are `policies.goals.GOALS`); only then is it in the spec,
    so the specs stored before the key still match."""
    spec = {
        "version": OBS_VERSION,
        "fields": list(OBS_FIELDS),
        "actions": list(ACTION_FIELDS),
        "scale": {
            "width_m": cfg.width_m, "height_m": cfg.height_m, "radar_range_m": cfg.radar_range_m,
            "pursuer_speed_max_m_s": cfg.pursuer_speed_max_m_s,
        },
        "action_limits": {"accel_max_m_s2": cfg.accel_max_m_s2, "heading_rate_max_rad_s": cfg.heading_rate_max_rad_s},
    }
    if goal != GOAL_FIELDS_DEFAULT:
        spec["goal"] = goal
    return spec


def goals(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """[B, A, 2] ENU goal point of each UAV: pursuers their rendezvous slot, the enemy the PA centre."""
    goal = np.empty_like(world.pos_m)
    goal[:, :-1] = rendezvous_points(world, cfg)
    goal[:, -1] = world.pa_center_m
    return goal


def observe(world: World, cfg: ScenarioConfig, geom: Geometry | None = None,
            goal_m: np.ndarray | None = None) -> np.ndarray:
    """[B, A, OBS_DIM] float32 normalised observations of every UAV. `goal_m` [B, U, 2] (ENU, m), if given: the
    point each pursuer's goal fields point at, instead of its encirclement slot (project choice; the observation
    spec then names it, `observation_spec(cfg, goal)`)."""
    geom = geometry(world) if geom is None else geom
    tracks = radar(world, geom, cfg)
    _, v_max = speed_limits(cfg, world.n_agents)
    B, A = world.alive.shape
    n_obj = geom.dist_m.shape[2]
    pos, heading, speed = world.pos_m, world.heading_rad, world.speed_m_s
    # target of each UAV: the enemy for pursuers, the nearest alive pursuer for the enemy (the geometry puts
    # pursuers that are not alive at infinity)
    target = _target_base(B, A).copy()                                                             # [B, A] flat
    target[:, -1] += geom.dist_m[:, -1, :A - 1].argmin(axis=1)
    target_heading = heading.reshape(-1)[target]
    target_speed = speed.reshape(-1)[target]
    # points [2 (x, y), B, A, 5], made relative to each UAV: goal, PA centre, target, guard post (the enemy has
    # none: its own position, zeros), the centre of the nearest NFZ (by edge distance; absent NFZs are at inf).
    # (x/y axis first: numpy's inner loop then runs over UAVs, not over a pair)
    pos_xy = pos.transpose(2, 0, 1)                                                                # [2, B, A]
    pa = world.pa_center_m.T                                                                       # [2, B]
    rel = np.empty((2, B, A, 5))
    rel[:, :, :-1, 0] = (rendezvous_points(world, cfg) if goal_m is None else goal_m).transpose(2, 0, 1)
    rel[:, :, -1, 0] = pa
    rel[:, :, :, 1] = pa[..., None]
    rel[:, :, :, 2] = pos_xy.reshape(2, -1)[:, target]
    rel[:, :, :-1, 3] = guard_posts(world, cfg).transpose(2, 0, 1)
    rel[:, :, -1, 3] = pos_xy[:, :, -1]
    if n_obj > A:
        nfz = geom.dist_m[:, :, A:].argmin(axis=2)                                                 # [B, A]
        nfz_edge = geom.dist_m.reshape(-1)[nfz + _object_starts(B, A, n_obj)]
        rel[:, :, :, 4] = world.nfz_center_m.reshape(-1, 2)[nfz + _world_starts(B, A, n_obj - A)].transpose(2, 0, 1)
    else:
        nfz_edge = np.full((B, A), np.inf)
        rel[:, :, :, 4] = pos_xy
    rel -= pos_xy[..., None]
    rx, ry = rel                                                                                   # [B, A, 5]
    ang = np.arctan2(ry, rx)
    polar = np.empty((B, A, 5, 2))       # (distance / diagonal, bearing / pi) of the five (NFZ: rescaled below)
    dist = polar[..., 0]
    rel *= rel
    np.add(rx, ry, out=dist)
    np.sqrt(dist, out=dist)
    dist *= 1.0 / cfg.diagonal_m
    # bearings beta = alpha - phi of the five, and the target's course (its heading minus the bearing to it)
    turn = np.empty((B, A, 6))
    np.subtract(heading[..., None], ang, out=turn[..., :5])
    np.subtract(target_heading, ang[..., 2], out=turn[..., 5])
    turn = wrap_pi_fast(turn)
    nfz_bearing = turn[..., 4] / np.pi
    turn *= 1.0 / np.pi
    polar[..., 1] = turn[..., :5]
    polar[:, -1, 3, 1] = 0.0

    obs = np.empty((B, A, OBS_DIM), dtype=np.float32)
    np.divide(pos, (cfg.width_m, cfg.height_m), out=obs[..., 0:2])
    np.divide(speed, v_max, out=obs[..., 2])
    np.divide(heading, np.pi, out=obs[..., 3])
    obs[..., 4:6] = polar[:, :, 0]
    np.divide(tracks.dist_m, cfg.radar_range_m, out=obs[..., 6:PAPER_OBS_DIM:2])
    np.divide(tracks.bearing_rad, np.pi, out=obs[..., 7:PAPER_OBS_DIM:2])
    extra = obs[..., PAPER_OBS_DIM:]
    extra[..., 0:4].reshape(B, A, 2, 2)[...] = polar[:, :, 1:3]    # PA (dist, bearing), target (dist, bearing)
    extra[..., 4] = turn[..., 5]
    np.divide(target_speed, v_max, out=extra[..., 5])
    extra[..., 6:8] = polar[:, :, 3]
    # nearest NFZ: edge distance / radar range clipped to 1 (an absent NFZ's inf clips to 1), bearing; (1, 0)
    # without one
    np.divide(np.minimum(np.maximum(nfz_edge, 0.0), cfg.radar_range_m), cfg.radar_range_m, out=extra[..., 8])
    extra[..., 9] = np.where(nfz_edge < np.inf, nfz_bearing, 0.0)
    if not np.logical_and.reduce(world.alive, axis=None):  # (x * 1 is x: nothing to do when all are alive)
        obs *= world.alive.astype(np.float32)[..., None]   # (a float32 factor: no bool-to-float cast in the loop)
    return obs


@functools.lru_cache(maxsize=64)
def _object_starts(B: int, A: int, n_obj: int) -> np.ndarray:
    """[B, A] int64 flat index into the geometry's [B, A, n_obj] of each UAV's first NFZ (object A); read-only."""
    starts = (np.arange(B * A, dtype=np.int64) * n_obj + A).reshape(B, A)
    starts.flags.writeable = False
    return starts


@functools.lru_cache(maxsize=64)
def _world_starts(B: int, A: int, K: int) -> np.ndarray:
    """[B, A] int64 flat index into [B, K] of each UAV's world's first NFZ; read-only."""
    starts = np.repeat(np.arange(B, dtype=np.int64) * K, A).reshape(B, A)
    starts.flags.writeable = False
    return starts


@functools.lru_cache(maxsize=64)
def _target_base(B: int, A: int) -> np.ndarray:
    """[B, A] int64 flat index into [B * A] of each world's enemy, and for the enemy itself of its world's first
    agent (the caller adds the nearest pursuer's index); read-only."""
    base = np.arange(B, dtype=np.int64)[:, None] * A + np.full(A, A - 1)
    base[:, -1] -= A - 1
    base.flags.writeable = False
    return base

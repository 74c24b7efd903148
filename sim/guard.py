"""Guard posts: the team's formation plan around the PA (project choice, not in the paper).

Posts sit on a circle around the PA, PA radius + (enemy distance - PA radius) x `RING_FRAC` / speed ratio,
clipped to `RING_MIN_M`..`RING_MAX_M` outside the PA edge, spread evenly over an arc of `ARC_BASE_RAD` x speed
ratio centred on the enemy's bearing from the PA (a full even ring at high ratios). Posts are matched to alive
pursuers by the cyclic rotation of their angular order around the PA with the least squared angle error, so
neighbours never cross. The plan needs every teammate's position (shared over comms) and the enemy's.

Used by the scripted pursuit (`policies.scripted.pursuers`) and, as a hint, by the observation (`sim.observe`,
fields `post_dist` / `post_bearing`), so a learned policy and the scripted one plan from the same formation.
"""

from __future__ import annotations

import functools

import numpy as np

from sim.config import ScenarioConfig
from sim.frames import wrap_pi
from sim.geometry import wrap_pi_fast
from sim.world import World

RING_FRAC = 0.5
RING_MIN_M = 3.0
RING_MAX_M = 25.0
ARC_BASE_RAD = 1.2


def guard_posts(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """[B, U, 2] ENU guard post of each pursuer slot (m); dead or absent slots get a post too (ignore it)."""
    U = world.n_pursuer_slots
    B = world.batch_size
    alive = world.alive[:, :U]
    ratio = cfg.evader_speed_max_m_s / cfg.pursuer_speed_max_m_s
    pa = world.pa_center_m
    pa_r = world.pa_radius_m[:, None]
    rel = world.pos_m - pa[:, None]                                                  # [B, A, 2] from the PA
    rel_x, rel_y = rel[..., 0], rel[..., 1]
    polar = np.arctan2(rel_y, rel_x)                                                 # [B, A] bearings
    D = np.hypot(rel_x[:, -1:], rel_y[:, -1:])                                       # [B, 1]
    phi_e = polar[:, -1:]                                                            # [B, 1]

    n = np.add.reduce(alive, 1, keepdims=True)                                       # [B, 1]
    # pa_r + clip(out, RING_MIN_M, RING_MAX_M): the same number as clipping pa_r + out to pa_r + the bounds, since
    # rounding pa_r + x is monotone in x
    ring = np.minimum(np.maximum((D - pa_r) * (RING_FRAC / ratio), RING_MIN_M), RING_MAX_M)
    ring += pa_r
    # match pursuers to posts: cyclic rotations of the angular order around the PA, least squared angle error
    bearing = wrap_pi_fast(polar[:, :U] - phi_e)                                     # [B, U]
    rank = np.where(alive, bearing, np.inf).argsort(axis=1, kind="stable").argsort(axis=1, kind="stable")
    posts, penalty = _post_tables(cfg, U)
    cand = rank + n * (U * U)
    ang = posts.reshape(-1)[cand[None] + _rotation_starts(U)]                        # [S, B, U] post angle
    error = wrap_pi_fast(bearing[None] - ang)
    error *= error
    cost = np.add.reduce(np.where(alive[None], error, 0.0), 2)                       # [S, B]
    cost += penalty.take(n[:, 0], axis=1)                                            # only n rotations
    my_ang = ang[cost.argmin(axis=0), _arange(B)] + phi_e                        # [B, U]
    out = np.empty((B, U, 2))                                                        # pa + ring (cos, sin)
    np.cos(my_ang, out=out[..., 0])
    np.sin(my_ang, out=out[..., 1])
    out *= ring[..., None]
    out += pa[:, None]
    return out


def _post_tables(cfg: ScenarioConfig, U: int) -> tuple[np.ndarray, np.ndarray]:
    """Per team size n = 0..U (0 planned as 1), cached on the config, read-only:
    [U + 1, S, U] the post angle (relative to the enemy's bearing from the PA) of the pursuer of angular rank r
    under rotation s, post_rel[(r + s) % n]; [S, U + 1] the cost penalty of rotation s, inf for s >= n."""
    cache = cfg.__dict__.setdefault("_guard_post_tables_cache", {})
    if U not in cache:
        ratio = cfg.evader_speed_max_m_s / cfg.pursuer_speed_max_m_s
        arc = min(ARC_BASE_RAD * ratio, 2 * np.pi)
        n = np.maximum(np.arange(U + 1), 1)[:, None]                                 # [U + 1, 1]
        nf = n.astype(float)
        k = np.arange(U)
        # post angles relative to the enemy's bearing, in angular order (a full ring wraps: still a cyclic order)
        if arc >= 2 * np.pi - 1e-6:
            post_rel = wrap_pi((2 * np.pi / nf) * k)                                 # [U + 1, U]
        else:
            post_rel = (arc / np.maximum(nf - 1, 1)) * k - (arc / 2) * (nf > 1)
        index = (k[None, None, :] + k[None, :, None]) % n[:, :, None]                # [U + 1, S, U]
        posts = np.take_along_axis(post_rel, index.reshape(U + 1, -1), axis=1).reshape(U + 1, U, U)
        penalty = np.where(k[:, None] < n[None, :, 0], 0.0, np.inf)                  # [S, U + 1]
        posts.flags.writeable = penalty.flags.writeable = False
        cache[U] = posts, penalty
    return cache[U]


@functools.lru_cache(maxsize=64)
def _rotation_starts(U: int) -> np.ndarray:
    """[U, 1, 1] int64 s * U: the offset of rotation s in a team size's [S, U] block of the post table (read-only)."""
    starts = (np.arange(U) * U)[:, None, None]
    starts.flags.writeable = False
    return starts


@functools.lru_cache(maxsize=64)
def _arange(n: int) -> np.ndarray:
    """np.arange(n), read-only (cached)."""
    a = np.arange(n)
    a.flags.writeable = False
    return a

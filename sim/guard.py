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
    rel_x = world.pos_m[..., 0] - pa[:, 0:1]                                         # [B, A] from the PA
    rel_y = world.pos_m[..., 1] - pa[:, 1:2]
    polar = np.arctan2(rel_y, rel_x)                                                 # [B, A] bearings
    D = np.hypot(rel_x[:, -1:], rel_y[:, -1:])                                       # [B, 1]
    phi_e = polar[:, -1:]                                                            # [B, 1]

    n = np.maximum(np.add.reduce(alive, 1, keepdims=True), 1)                        # [B, 1], at least 1
    nf = n.astype(float)
    ring = np.minimum(np.maximum(pa_r + (D - pa_r) * (RING_FRAC / ratio), pa_r + RING_MIN_M), pa_r + RING_MAX_M)
    arc = min(ARC_BASE_RAD * ratio, 2 * np.pi)
    k = _arange(U)
    # post angles relative to the enemy's bearing, in angular order (a full ring wraps: still a cyclic order)
    if arc >= 2 * np.pi - 1e-6:
        post_rel = wrap_pi_fast((2 * np.pi / nf) * k)                                # [B, U]
    else:
        post_rel = (arc / np.maximum(nf - 1, 1)) * k - (arc / 2) * (nf > 1)
    # match pursuers to posts: cyclic rotations of the angular order around the PA, least squared angle error
    bearing = wrap_pi_fast(polar[:, :U] - phi_e)                                     # [B, U]
    rank = np.argsort(np.argsort(np.where(alive, bearing, np.inf), axis=1, kind="stable"), axis=1, kind="stable")
    cand = rank[None] + k[:, None, None]                                             # [S, B, U] post index
    cand %= n[None]
    cand += (_arange(B) * U)[None, :, None]
    ang = post_rel.reshape(-1)[cand]                                                 # [S, B, U]
    error = wrap_pi_fast(bearing[None] - ang)
    error *= error
    cost = np.add.reduce(np.where(alive[None], error, 0.0), 2)                       # [S, B]
    cost[k[:, None] >= n[None, :, 0]] = np.inf       # only n rotations (n = 0 counts as 1: all costs are 0)
    my_ang = ang[np.argmin(cost, axis=0), _arange(B)] + phi_e                        # [B, U]
    out = np.empty((B, U, 2))
    for axis, trig in enumerate((np.cos, np.sin)):  # pa + ring (cos, sin): one axis at a time (no pair loops)
        coord = out[..., axis]
        trig(my_ang, out=coord)
        coord *= ring
        coord += pa[:, axis:axis + 1]
    return out


@functools.lru_cache(maxsize=64)
def _arange(n: int) -> np.ndarray:
    """np.arange(n), read-only (cached)."""
    a = np.arange(n)
    a.flags.writeable = False
    return a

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

import numpy as np

from sim.config import ScenarioConfig
from sim.frames import wrap_pi
from sim.world import World

RING_FRAC = 0.5
RING_MIN_M = 3.0
RING_MAX_M = 25.0
ARC_BASE_RAD = 1.2


def guard_posts(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """[B, U, 2] ENU guard post of each pursuer slot (m); dead or absent slots get a post too (ignore it)."""
    U = world.n_pursuer_slots
    B = world.batch_size
    pos = world.pos_m[:, :U]
    alive = world.alive[:, :U]
    ratio = cfg.evader_speed_max_m_s / cfg.pursuer_speed_max_m_s
    pa = world.pa_center_m
    pa_r = world.pa_radius_m[:, None]
    threat = world.pos_m[:, -1] - pa
    D = np.hypot(threat[:, 0], threat[:, 1])[:, None]                                # [B, 1]
    phi_e = np.arctan2(threat[:, 1], threat[:, 0])[:, None]                          # [B, 1]

    n = alive.sum(axis=1, keepdims=True)                                             # [B, 1]
    nf = np.maximum(n, 1).astype(float)
    ring = np.clip(pa_r + (D - pa_r) * (RING_FRAC / ratio), pa_r + RING_MIN_M, pa_r + RING_MAX_M)
    arc = min(ARC_BASE_RAD * ratio, 2 * np.pi)
    k = np.arange(U)
    # post angles relative to the enemy's bearing, in angular order (a full ring wraps: still a cyclic order)
    if arc >= 2 * np.pi - 1e-6:
        post_rel = wrap_pi((2 * np.pi / nf) * k)                                     # [B, U]
    else:
        post_rel = (arc / np.maximum(nf - 1, 1)) * k - (arc / 2) * (nf > 1)
    # match pursuers to posts: cyclic rotations of the angular order around the PA, least squared angle error
    rel_p = pos - pa[:, None]
    bearing = wrap_pi(np.arctan2(rel_p[..., 1], rel_p[..., 0]) - phi_e)               # [B, U]
    rank = np.argsort(np.argsort(np.where(alive, bearing, np.inf), axis=1, kind="stable"), axis=1, kind="stable")
    shifts = k[:, None, None]                                                        # [S, 1, 1]
    cand = (rank[None] + shifts) % np.maximum(n, 1)[None]                            # [S, B, U] post index
    ang = post_rel.ravel()[cand + (np.arange(B) * U)[None, :, None]]                 # [S, B, U]
    cost = (np.where(alive[None], wrap_pi(bearing[None] - ang), 0.0) ** 2).sum(axis=2)   # [S, B]
    cost[k[:, None] >= n[None, :, 0]] = np.inf
    my_ang = ang[np.argmin(cost, axis=0), np.arange(B)] + phi_e                      # [B, U]
    out = np.empty((B, U, 2))
    out[..., 0] = np.cos(my_ang)
    out[..., 1] = np.sin(my_ang)
    out *= ring[..., None]
    out += pa[:, None]
    return out

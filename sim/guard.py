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
    D = np.linalg.norm(threat, axis=-1, keepdims=True)                               # [B, 1]
    phi_e = np.arctan2(threat[:, 1], threat[:, 0])[:, None]                          # [B, 1]

    n = alive.sum(axis=1, keepdims=True)                                             # [B, 1]
    nf = np.maximum(n, 1).astype(float)
    ring = np.clip(pa_r + (D - pa_r) * RING_FRAC / ratio, pa_r + RING_MIN_M, pa_r + RING_MAX_M)
    arc = np.clip(ARC_BASE_RAD * ratio, 0.0, 2 * np.pi) * np.ones_like(ring)         # [B, 1]
    full = arc >= 2 * np.pi - 1e-6
    spacing = np.where(full, 2 * np.pi / nf, arc / np.maximum(nf - 1, 1))
    first = np.where(full, 0.0, -arc / 2) * (nf > 1)
    k = np.arange(U)[None, :]
    post_ang = phi_e + first + spacing * k                                           # [B, U] post angles
    post_ang = np.where(k < n, post_ang, 10.0 * np.pi)
    # match pursuers to posts: cyclic rotations of the angular order around the PA, least squared angle error
    rel_p = pos - pa[:, None]
    bearing = wrap_pi(np.arctan2(rel_p[..., 1], rel_p[..., 0]) - phi_e)               # [B, U]
    key = np.where(alive, bearing, np.inf)
    rank = np.argsort(np.argsort(key, axis=1, kind="stable"), axis=1, kind="stable")  # [B, U]
    post_rel = wrap_pi(post_ang - phi_e)
    post_order = np.argsort(np.where(k < n, post_rel, 10.0 * np.pi), axis=1, kind="stable")  # posts sorted by angle
    shifts = np.arange(U)[:, None, None]
    cand = (rank[None] + shifts) % np.maximum(n, 1)[None]                            # [S, B, U] index into sorted
    post_idx = np.take_along_axis(np.broadcast_to(post_order, (U, B, U)), cand, axis=2)
    ang = np.take_along_axis(np.broadcast_to(post_rel, (U, B, U)), post_idx, axis=2)
    err = wrap_pi(bearing[None] - ang)
    cost = np.where(alive[None], err ** 2, 0.0).sum(axis=2)
    cost = np.where(shifts[:, :, 0] < n[None, :, 0], cost, np.inf)
    best = np.argmin(cost, axis=0)
    my_ang = np.take_along_axis(ang, best[None, :, None], axis=0)[0] + phi_e         # [B, U]
    return pa[:, None] + ring[..., None] * np.stack([np.cos(my_ang), np.sin(my_ang)], axis=-1)

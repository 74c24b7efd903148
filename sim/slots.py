"""Encirclement slot assignment on plain arrays (sec. 2.2.3), below both `sim.world` and `sim.encircle`.

`sim.world.build_world` assigns slots to the world it builds and `sim.encircle` assigns them at reset and when the
number of alive pursuers changes; both call this module, which needs neither. The rule is described in
`sim.encircle`'s docstring: slot 0 on the enemy's line to the PA, the pursuers' angular order around the enemy
kept, and among its n cyclic rotations the one with the least squared angular error.
"""

from __future__ import annotations

import numpy as np

from sim.frames import wrap_pi


def reference_angle(pos_m: np.ndarray, pa_center_m: np.ndarray) -> np.ndarray:
    """[B] ENU bearing from the enemy (the last agent of `pos_m` [B, A, 2]) to the PA centre `pa_center_m` [B, 2]
    (rad)."""
    d = pa_center_m - pos_m[:, -1]
    return np.arctan2(d[:, 1], d[:, 0])


def assigned_slots(pos_m: np.ndarray, alive: np.ndarray, pa_center_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Slots for every world: (slot [B, A] int64, -1 for the enemy and pursuers not alive; n_slots [B] int64, the
    alive pursuers), from positions `pos_m` [B, A, 2] (enemy last), `alive` [B, A] and the PA centre [B, 2]."""
    n_pursuers = pos_m.shape[1] - 1
    alive = alive[:, :-1]
    rel = pos_m[:, :-1] - pos_m[:, -1:]
    bearing = wrap_pi(np.arctan2(rel[..., 1], rel[..., 0]) - reference_angle(pos_m, pa_center_m)[:, None])  # [B, U]
    order_key = np.where(alive, bearing, np.inf)
    rank = np.argsort(np.argsort(order_key, axis=1, kind="stable"), axis=1, kind="stable")   # [B, U]
    n_alive = alive.sum(axis=1)
    n = np.maximum(n_alive, 1)[:, None]
    shifts = np.arange(n_pursuers)[:, None, None]                                              # [S, 1, 1]
    slot_candidates = (rank[None] + shifts) % n[None]                                          # [S, B, U]
    error = wrap_pi(bearing[None] - 2 * np.pi * slot_candidates / n[None])
    cost = np.where(alive[None], error**2, 0.0).sum(axis=2)                                     # [S, B]
    cost = np.where(shifts[:, :, 0] < n_alive[None], cost, np.inf)                              # only n shifts
    best = np.argmin(cost, axis=0)                                                              # [B]
    slot = np.take_along_axis(slot_candidates, best[None, :, None], axis=0)[0]
    slot = np.where(alive, slot, -1)
    full_slot = np.concatenate([slot, np.full((pos_m.shape[0], 1), -1)], axis=1)
    return full_slot.astype(np.int64), n_alive.astype(np.int64)

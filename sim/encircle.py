"""The encirclement circle (sec. 2.2.3): each pursuer's rendezvous slot around the enemy.

Slots: n = alive pursuers, evenly spaced 2*pi/n apart on a circle of radius `encircle_radius_m` around the enemy.
Slot 0 lies on the enemy's straight line to the PA (the slot that blocks its path); slot k at
`phi_ref + 2*pi*k/n`, counter-clockwise (ENU), where phi_ref is the ENU bearing from the enemy to the PA centre.
(The paper fixes the spacing but not the circle's rotation: anchoring it on the enemy-to-PA line is the
project's choice.)

Assignment: which pursuer owns which slot is decided only at reset and when the number of alive pursuers changes,
so it is stable between steps. It keeps the pursuers' angular order around the enemy and picks, among the n
cyclic rotations of that order, the one with the least squared angular error between each pursuer's bearing from
the enemy and its slot's angle.
"""

from __future__ import annotations

import numpy as np

from sim.config import ScenarioConfig
from sim.frames import wrap_pi
from sim.world import World


def reference_angle(world: World) -> np.ndarray:
    """[B] ENU bearing from the enemy to the PA centre (rad)."""
    d = world.pa_center_m - world.pos_m[:, -1]
    return np.arctan2(d[:, 1], d[:, 0])


def slot_angles(world: World) -> np.ndarray:
    """[B, U] ENU angle of each pursuer's slot seen from the enemy (0 for pursuers without a slot)."""
    n = np.maximum(world.n_slots, 1)[:, None]
    slot = np.maximum(world.slot[:, :-1], 0)
    return reference_angle(world)[:, None] + 2 * np.pi * slot / n


def rendezvous_points(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """[B, U, 2] ENU position of each pursuer's slot (m)."""
    angle = slot_angles(world)
    points = np.empty(angle.shape + (2,))                                             # enemy + R (cos, sin)
    np.cos(angle, out=points[..., 0])
    np.sin(angle, out=points[..., 1])
    points *= cfg.encircle_radius_m
    points += world.pos_m[:, -1:]
    return points


def chord_table(cfg: ScenarioConfig, U: int) -> np.ndarray:
    """[U + 1, U + 1] d_expect_ij by (slots on the circle n, slot gap): 2 R |sin(pi gap / n)| (cached)."""
    cache = cfg.__dict__.setdefault("_chord_table_cache", {})
    if U not in cache:
        n = np.maximum(np.arange(U + 1), 1)[:, None]
        gap = np.arange(U + 1)[None, :]
        table = 2 * cfg.encircle_radius_m * np.abs(np.sin(np.pi * gap / n))
        table.flags.writeable = False
        cache[U] = table
    return cache[U]


def assign_slots(world: World, mask: np.ndarray | None = None) -> World:
    """Reassign slots in the worlds where `mask` [B] is True (all if None); see the module docstring."""
    n_pursuers = world.n_pursuer_slots
    alive = world.alive[:, :-1]
    rel = world.pos_m[:, :-1] - world.pos_m[:, -1:]
    bearing = wrap_pi(np.arctan2(rel[..., 1], rel[..., 0]) - reference_angle(world)[:, None])  # [B, U]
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
    full_slot = np.concatenate([slot, np.full((world.batch_size, 1), -1)], axis=1)
    if mask is not None:
        full_slot = np.where(mask[:, None], full_slot, world.slot)
        n_alive = np.where(mask, n_alive, world.n_slots)
    return world.replace(slot=full_slot.astype(np.int64), n_slots=n_alive.astype(np.int64))

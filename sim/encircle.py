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

from sim import slots
from sim.config import ScenarioConfig
from sim.derived import derived
from sim.world import World


def reference_angle(world: World) -> np.ndarray:
    """[B] ENU bearing from the enemy to the PA centre (rad)."""
    return slots.reference_angle(world.pos_m, world.pa_center_m)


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
    """[U + 1, U + 1] d_expect_ij by (slots on the circle n, slot gap): 2 R |sin(pi gap / n)| (read-only, in
    sim.derived)."""
    cache = derived(cfg).chord_table
    if U not in cache:
        n = np.maximum(np.arange(U + 1), 1)[:, None]
        gap = np.arange(U + 1)[None, :]
        table = 2 * cfg.encircle_radius_m * np.abs(np.sin(np.pi * gap / n))
        table.flags.writeable = False
        cache[U] = table
    return cache[U]


def assign_slots(world: World, mask: np.ndarray | None = None) -> World:
    """Reassign slots in the worlds where `mask` [B] is True (all if None); see the module docstring."""
    slot, n_slots = slots.assigned_slots(world.pos_m, world.alive, world.pa_center_m)
    if mask is not None:
        slot = np.where(mask[:, None], slot, world.slot)
        n_slots = np.where(mask, n_slots, world.n_slots)
    return world.replace(slot=slot.astype(np.int64), n_slots=n_slots.astype(np.int64))

"""Deterministic test policies behind the `sim.policy` interface."""

from __future__ import annotations

import numpy as np

from sim.config import ScenarioConfig
from sim.encircle import rendezvous_points
from sim.policy import steer
from sim.world import World


def to_slots(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """Every pursuer turns toward its encirclement slot at full speed: smooth in its inputs, so the rounding of
    float32 telemetry does not grow into different decisions (the scripted baseline's discrete choices do)."""
    goal = rendezvous_points(world, cfg) - world.pos_m[:, :-1]
    heading = np.concatenate([np.arctan2(goal[..., 1], goal[..., 0]), world.heading_rad[:, -1:]], axis=1)
    return steer(world, cfg, heading, np.full(heading.shape, cfg.pursuer_speed_max_m_s))


def circling(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """Every UAV circles at its minimum speed (for benchmarks and fault tests: nothing ends the episode)."""
    actions = np.zeros((world.batch_size, world.n_agents, 2))
    actions[..., 0] = -cfg.accel_max_m_s2
    actions[..., 1] = cfg.heading_rate_max_rad_s
    return actions


def wrong_shape(world: World, cfg: ScenarioConfig) -> np.ndarray:
    return np.zeros((world.batch_size, 2))


def weaving_enemy(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """The enemy weaves toward the PA at full speed, whatever the pursuers do (smooth and not reactive, so the
    parity test measures the pursuers' path through MAVLink, not a planner's discrete choices)."""
    to_pa = world.pa_center_m - world.pos_m[:, -1]
    heading = world.heading_rad.copy()
    heading[:, -1] = np.arctan2(to_pa[:, 1], to_pa[:, 0]) + 0.7 * np.sin(0.08 * world.step)
    speed = np.zeros(heading.shape)
    speed[:, -1] = cfg.evader_speed_max_m_s
    return steer(world, cfg, heading, speed)

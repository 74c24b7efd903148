"""The full task step: actions -> kinematics -> events -> rewards -> new world. Pure: returns a new World."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.config import ScenarioConfig
from sim.encircle import assign_slots
from sim.events import Events, detect
from sim.geometry import Geometry, geometry, without_agents
from sim.kinematics import integrate
from sim.rewards import rewards
from sim.world import World, agent_names, speed_limits


@dataclass(frozen=True)
class StepResult:
    rewards: np.ndarray   # [B, A] float64
    lost: np.ndarray      # [B, A] bool, lost this step
    outcome: np.ndarray   # [B] int8 Outcome after the step
    events: Events
    geometry: Geometry    # of the new world (lost UAVs removed): pass to observe() to skip recomputing it


class ActionError(ValueError):
    """An action is NaN or infinite: a bug upstream, never silently clipped."""


def check_actions(world: World, actions: np.ndarray) -> None:
    expected = (world.batch_size, world.n_agents, 2)
    if actions.shape != expected:
        raise ActionError(f"actions must have shape {expected} (worlds, agents, [accel, heading rate]), "
                          f"got {actions.shape}")
    if np.isfinite(np.add.reduce(actions, axis=None)):  # one reduction on the hot path
        return
    bad = ~np.isfinite(actions).all(axis=2) & world.alive
    if bad.any():
        b, a = np.argwhere(bad)[0]
        name = agent_names(world.n_pursuer_slots)[a]
        raise ActionError(f"action of {name} in world {b} is not finite: {actions[b, a].tolist()} "
                          f"({int(bad.sum())} bad action(s) in all)")


def clip_actions(actions, cfg: ScenarioConfig) -> tuple[np.ndarray, np.ndarray]:
    """(accel, heading rate) of actions [..., 2] clipped to +-accel_max_m_s2 and +-heading_rate_max_rad_s: the
    limits every consumer of an action applies (the step, the bridge's setpoints)."""
    actions = np.asarray(actions, dtype=np.float64)
    accel = np.minimum(np.maximum(actions[..., 0], -cfg.accel_max_m_s2), cfg.accel_max_m_s2)
    rate = np.minimum(np.maximum(actions[..., 1], -cfg.heading_rate_max_rad_s), cfg.heading_rate_max_rad_s)
    return accel, rate


def step(world: World, actions: np.ndarray, cfg: ScenarioConfig) -> tuple[World, StepResult]:
    """Advance every running world one step of `cfg.dt_s`.

    actions [B, A, 2]: (linear acceleration m/s^2, heading rate rad/s, ENU: positive turns counter-clockwise),
    clipped to +-accel_max_m_s2 and +-heading_rate_max_rad_s. Agents not alive and worlds already finished do not move.
    """
    actions = np.asarray(actions, dtype=np.float64)
    check_actions(world, actions)
    active = world.outcome == 0
    moving = world.alive & active[:, None]
    accel, rate = clip_actions(actions, cfg)
    v_min, v_max = speed_limits(cfg, world.n_agents)
    pos, speed, heading = integrate(world.pos_m, world.speed_m_s, world.heading_rad, accel, rate, cfg.dt_s,
                                    v_min, v_max)
    if not np.logical_and.reduce(moving, axis=None):
        pos = np.where(moving[..., None], pos, world.pos_m)
        speed = np.where(moving, speed, world.speed_m_s)
        heading = np.where(moving, heading, world.heading_rad)
    moved = world.replace(pos_m=pos, speed_m_s=speed, heading_rad=heading, step=world.step + active)
    geom = geometry(moved)
    events = detect(moved, geom, cfg, active)
    reward = rewards(world, moved, geom, events, cfg)
    if np.logical_or.reduce(events.lost, axis=None):
        alive = moved.alive & ~events.lost
        geom_after = without_agents(geom, events.lost)
    else:
        alive, geom_after = moved.alive, geom
    after = moved.replace(alive=alive, outcome=events.outcome)
    changed = (np.add.reduce(alive[:, :-1], 1) != world.n_slots) & active
    if np.logical_or.reduce(changed, axis=None):
        after = assign_slots(after, changed)
    return after, StepResult(reward, events.lost, events.outcome, events, geom_after)

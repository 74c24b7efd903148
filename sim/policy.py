"""The policy interface every command flies.

A policy is any callable `policy(world, cfg) -> actions` where
- `world` is a read-only `sim.world.World` (batched, ENU, SI units; see its docstring) and `cfg` the scenario;
- `actions` is `[B, A, 2]`: (linear acceleration m/s^2, heading rate rad/s, positive counter-clockwise) for every
  agent. The caller keeps the rows of the side the policy flies (pursuer slots 0..U-1, or the enemy, the last row)
  and ignores the rest; the step clips them to the limits.
`module:function` names such a callable; see `policies.loader.load_policy`.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from sim.config import ScenarioConfig
from sim.frames import wrap_pi
from sim.world import World

Policy = Callable[[World, ScenarioConfig], np.ndarray]


def combine(world: World, cfg: ScenarioConfig, pursuers: Policy, evader: Policy,
            seen: World | None = None) -> np.ndarray:
    """[B, A, 2] actions: the pursuer policy's rows for the pursuers, the evader policy's last row. With `seen`
    (the world as the pursuers' sensors show it, `sim.air`) the pursuers decide on it, the enemy on `world`."""
    actions = np.array(pursuers(world if seen is None else seen, cfg), dtype=np.float64, copy=True)
    actions[:, -1] = np.asarray(evader(world, cfg))[:, -1]
    return actions


def steer(world: World, cfg: ScenarioConfig, heading_cmd_rad: np.ndarray, speed_cmd_m_s: np.ndarray) -> np.ndarray:
    """[B, A, 2] actions that turn toward `heading_cmd_rad` [B, A] and reach `speed_cmd_m_s` [B, A] as fast as the
    limits allow within one step (the inverse of eq. 2 for one step)."""
    rate = np.clip(wrap_pi(heading_cmd_rad - world.heading_rad) / cfg.dt_s,
                   -cfg.heading_rate_max_rad_s, cfg.heading_rate_max_rad_s)
    accel = np.clip((speed_cmd_m_s - world.speed_m_s) / cfg.dt_s, -cfg.accel_max_m_s2, cfg.accel_max_m_s2)
    return np.stack([accel, rate], axis=-1)

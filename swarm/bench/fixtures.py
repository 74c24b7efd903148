"""Public fixtures of the benchmarks and the soak: the benchmark scenario, circling policies and a grid of pursuers.

`bench_scenario()` has no NFZs and a time limit no run reaches, so nothing ends an episode during a measurement;
`circling_evader` (the enemy) and `circling` (every UAV) circle and cost nothing, so the figures measure the SITL or
the bridge and not a policy; `grid_world(cfg, n)` places n pursuers 40 m apart (they never collide while circling).
`swarm.bench.grid_sitl` serves that grid from a child process.
"""

from __future__ import annotations

import numpy as np

from sim.config import ScenarioConfig
from sim.encircle import assign_slots
from sim.scenario import sample_worlds
from sim.world import World


def bench_scenario() -> ScenarioConfig:
    """The benchmarks' scenario: no NFZs and a time limit no measurement reaches, so no episode ends."""
    return ScenarioConfig(n_nfz=0, time_limit_s=1e5)


def circling_evader(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """The enemy circles at its minimum speed and the turn-rate limit (stays clear of everything)."""
    actions = np.zeros((world.batch_size, world.n_agents, 2))
    actions[:, -1, 0] = (cfg.evader_speed_min_m_s - world.speed_m_s[:, -1]) / cfg.dt_s
    actions[:, -1, 1] = cfg.heading_rate_max_rad_s
    return actions


def circling(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """Every UAV circles at its minimum pursuer speed and the turn-rate limit: a policy that costs nothing, so a
    benchmark measures the bridge and not the policy."""
    actions = np.zeros((world.batch_size, world.n_agents, 2))
    actions[..., 0] = (cfg.pursuer_speed_min_m_s - world.speed_m_s) / cfg.dt_s
    actions[..., 1] = cfg.heading_rate_max_rad_s
    return actions


def grid_world(cfg: ScenarioConfig, n: int) -> World:
    """n pursuers on a grid 40 m apart (no collisions while they circle), the enemy from a sampled world."""
    base = sample_worlds(cfg.with_team_size(1), np.random.default_rng(0), 1)
    A = n + 1
    side = int(np.ceil(np.sqrt(n)))
    grid = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:n] * 40.0 + 40.0
    pos = np.zeros((1, A, 2))
    pos[0, :n], pos[0, -1] = grid, base.pos_m[0, -1]
    speed = np.full((1, A), cfg.pursuer_speed_min_m_s)
    speed[0, -1] = cfg.evader_speed_min_m_s
    world = World(pos_m=pos, speed_m_s=speed, heading_rad=np.zeros((1, A)), alive=np.ones((1, A), bool),
                  present=np.ones((1, A), bool), slot=np.full((1, A), -1, dtype=np.int64),
                  n_slots=np.zeros(1, dtype=np.int64), pa_center_m=base.pa_center_m, pa_radius_m=base.pa_radius_m,
                  nfz_center_m=base.nfz_center_m, nfz_radius_m=base.nfz_radius_m, nfz_present=base.nfz_present,
                  step=np.zeros(1, dtype=np.int64), outcome=np.zeros(1, dtype=np.int8))
    return assign_slots(world)

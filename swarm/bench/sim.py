"""`swarm bench sim`: steps per second of the full task step against a bare-kinematics reference.

Measured in the same run: (1) the reference, eq. 2 kinematics alone on the same arrays; (2) the full task step
(`sim.step.step` + `sim.observe.observe`: physics, sensing, events, rewards, observations) at B = 1, 64, 1024, 8192
with 6 pursuers, 1 enemy and 6 NFZs; (3) the PettingZoo env (B = 1), dicts in and out. The figure to read is the
ratio to the reference, which is robust to the machine's load; absolute rates are printed beside it.
Each rate is the best of 5 bursts.
"""

from __future__ import annotations

import json
import time

import numpy as np

from sim.config import ScenarioConfig
from sim.kinematics import integrate
from sim.observe import observe
from sim.scenario import sample_worlds
from sim.step import step
from sim.world import speed_limits

BATCH_SIZES = (1, 64, 1024, 8192)


def best_rate(fn, min_time_s: float, repeats: int = 5) -> float:
    """Calls per second of fn(): the best of `repeats` timed bursts of about min_time_s / repeats each, after one
    warm-up call (the best burst is the one least disturbed by other work on the machine, as with timeit)."""
    fn()
    best = 0.0
    for _ in range(repeats):
        calls, start = 0, time.perf_counter()
        while True:
            fn()
            calls += 1
            elapsed = time.perf_counter() - start
            if elapsed >= min_time_s / repeats:
                break
        best = max(best, calls / elapsed)
    return best


def _full_step(cfg: ScenarioConfig, batch: int):
    world = sample_worlds(cfg, np.random.default_rng(0), batch)
    actions = np.random.default_rng(1).uniform(-0.2, 0.2, (batch, world.n_agents, 2))

    def run():
        after, res = step(world, actions, cfg)
        observe(after, cfg, res.geometry)
    return run


def _kinematics(cfg: ScenarioConfig, batch: int):
    world = sample_worlds(cfg, np.random.default_rng(0), batch)
    v_min, v_max = speed_limits(cfg, world.n_agents)
    accel = np.zeros(world.speed_m_s.shape)

    def run():
        integrate(world.pos_m, world.speed_m_s, world.heading_rad, accel, accel, cfg.dt_s, v_min, v_max)
    return run


def _pettingzoo(cfg: ScenarioConfig):
    from sim.pettingzoo_env import PursuitParallelEnv

    env = PursuitParallelEnv(cfg)
    env.reset(seed=0)
    action = np.zeros(2, np.float32)

    def run():
        if not env.agents:
            env.reset()
        env.step({agent: action for agent in env.agents})
    return run


def run_bench_sim(json_out: bool = False, min_time_s: float = 1.5, batch_sizes=BATCH_SIZES) -> dict:
    cfg = ScenarioConfig(n_pursuers_min=6, n_pursuers_max=6, n_nfz=6)
    agents = cfg.n_pursuers_max + 1
    rows = []
    for batch in batch_sizes:
        ref = best_rate(_kinematics(cfg, batch), min_time_s / 2) * batch
        full = best_rate(_full_step(cfg, batch), min_time_s) * batch
        rows.append({"env": "batched", "batch": batch, "env_steps_per_s": full, "agent_steps_per_s": full * agents,
                     "kinematics_env_steps_per_s": ref, "ratio_to_kinematics": full / ref})
    ref1 = best_rate(_kinematics(cfg, 1), min_time_s / 2)
    pz = best_rate(_pettingzoo(cfg), min_time_s)
    rows.append({"env": "pettingzoo", "batch": 1, "env_steps_per_s": pz, "agent_steps_per_s": pz * agents,
                 "kinematics_env_steps_per_s": ref1, "ratio_to_kinematics": pz / ref1})
    result = {"benchmark": "sim", "pursuers": cfg.n_pursuers_max, "nfz": cfg.n_nfz, "rows": rows}
    if json_out:
        print(json.dumps(result, indent=2))
    else:
        print(f"full task step, {cfg.n_pursuers_max} pursuers + 1 enemy, {cfg.n_nfz} NFZs "
              f"(reference: eq. 2 kinematics alone, same run)")
        print(f"{'env':<11}{'B':>6}{'env-steps/s':>14}{'agent-steps/s':>16}{'kinematics/s':>15}{'ratio':>8}")
        for r in rows:
            print(f"{r['env']:<11}{r['batch']:>6}{r['env_steps_per_s']:>14,.0f}{r['agent_steps_per_s']:>16,.0f}"
                  f"{r['kinematics_env_steps_per_s']:>15,.0f}{r['ratio_to_kinematics']:>8.3f}")
    return result

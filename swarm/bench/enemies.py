"""`swarm bench enemies`: how long the reference enemies take to decide one step, against the world's own step.

Measured in the same run, at B = 32 and 256 worlds (6 pursuers, 6 NFZs, ratio 1.4, mid-episode: 40 steps of the
scripted pursuit against the scripted enemy from `sim.scenario.sample_worlds`): (1) the reference, the full task
step (`sim.step.step` + `sim.observe.observe`); (2) each attacker's call (`scripted`, `planning`, `feinting`);
(3) the planning attacker scoring every world in one block (`policies.enemies.planning.BLOCK_WORLDS` lifted), the
way it planned before the blocks. The figure to read is the ratio of the world's step rate to the enemy's (how
many world steps one enemy step costs), robust to the machine's load; absolute times are printed beside it. The
variants are measured in turn, ROUNDS rounds of bursts each (`swarm.bench.sim.best_rate`), and each row keeps its
best.
"""

from __future__ import annotations

import json

import numpy as np

from sim.config import ScenarioConfig
from sim.observe import observe
from sim.policy import combine
from sim.scenario import sample_worlds
from sim.step import step
from swarm.bench.sim import best_rate

BATCH_SIZES = (32, 256)
WARM_STEPS = 40
ROUNDS = 3                  # interleaved rounds per batch size (the best of each row is kept)


def _mid_episode(cfg: ScenarioConfig, batch: int):
    from policies import scripted

    world = sample_worlds(cfg, np.random.default_rng(0), batch)
    for _ in range(WARM_STEPS):
        world, _ = step(world, combine(world, cfg, scripted.pursuers, scripted.evader), cfg)
    return world.replace(outcome=np.zeros_like(world.outcome)).read_only()


def _enemies():
    from policies import scripted
    from policies.enemies.feint import FeintingAttacker
    from policies.enemies.planning import PlanningAttacker
    return {"scripted": lambda: scripted.evader, "planning": PlanningAttacker, "feinting": FeintingAttacker}


def run_bench_enemies(json_out: bool = False, min_time_s: float = 6.0, batch_sizes=BATCH_SIZES) -> dict:
    from policies.enemies import planning

    cfg = ScenarioConfig(n_pursuers_min=6, n_pursuers_max=6, n_nfz=6, speed_ratio=1.4)
    actions = np.zeros((1, cfg.n_pursuers_max + 1, 2))
    rows = []
    for batch in batch_sizes:
        world = _mid_episode(cfg, batch)
        acts = np.broadcast_to(actions, (batch,) + actions.shape[1:])

        def world_step():
            after, res = step(world, acts, cfg)
            observe(after, cfg, res.geometry)
        variants = [(name, make(), None) for name, make in _enemies().items()]
        variants.append(("planning, one block", _enemies()["planning"](), 10 ** 9))
        # every variant (and the reference) once a round, ROUNDS rounds, the best of each kept: a row measured at a
        # quiet moment and the next at a busy one gave the same planner 152 and 212 ms at B = 256 in one burst each
        ref, rates = 0.0, [0.0] * len(variants)
        for _ in range(ROUNDS):
            ref = max(ref, best_rate(world_step, min_time_s / (2 * ROUNDS)))
            for i, (_, enemy, block) in enumerate(variants):
                saved = planning.BLOCK_WORLDS
                if block is not None:
                    planning.BLOCK_WORLDS = block
                try:
                    rates[i] = max(rates[i], best_rate(lambda: enemy(world, cfg), min_time_s / ROUNDS))
                finally:
                    planning.BLOCK_WORLDS = saved
        for (name, _, _), rate in zip(variants, rates):
            rows.append({"enemy": name, "batch": batch, "ms_per_step": 1e3 / rate,
                         "world_steps_per_s": rate * batch, "world_ms_per_step": 1e3 / ref,
                         "world_steps_per_enemy_step": ref / rate})
    result = {"benchmark": "enemies", "pursuers": cfg.n_pursuers_max, "nfz": cfg.n_nfz,
              "speed_ratio": cfg.speed_ratio, "block_worlds": planning.BLOCK_WORLDS, "rows": rows}
    if json_out:
        print(json.dumps(result, indent=2))
    else:
        print(f"one enemy step, {cfg.n_pursuers_max} pursuers, {cfg.n_nfz} NFZs, ratio {cfg.speed_ratio:g}, "
              f"mid-episode (reference: the full task step, same run)")
        print(f"{'enemy':<22}{'B':>5}{'ms/step':>10}{'worlds/s':>11}{'world ms':>10}{'x world step':>14}")
        for r in rows:
            print(f"{r['enemy']:<22}{r['batch']:>5}{r['ms_per_step']:>10.2f}{r['world_steps_per_s']:>11,.0f}"
                  f"{r['world_ms_per_step']:>10.2f}{r['world_steps_per_enemy_step']:>14.1f}")
    return result

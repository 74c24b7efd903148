"""`swarm bench train`: the from-scratch learner's throughput (`policies.fast_td3`), against the world's own step
rate measured in the same run.

Four figures, measured in alternating rounds (so drifting machine load hits all alike), medians over the rounds:
- world: `BatchedPursuitEnv.step` alone with fixed zero actions (every UAV flies straight on), world-steps/s at the
  bench's number of worlds: the reference;
- rollout: `Run.collect` as training calls it (actor forward + exploration noise + the enemy's policy + the world's
  step + the n-step replay), world-steps/s, with the share of each part;
- learner: `FastTD3.update` on batches sampled from that replay (sampling included), samples/s = batch size x
  updates/s;
- the training loop: one collect and `updates_per_step` updates (`Run.learn`), world-steps/s, measured.
Each is printed as an absolute figure and as a ratio to the world's own rate, beside the issue-20 targets on two
cores (50,000 world-steps/s in rollouts, 100,000 samples/s through the learner) and whether they are met.

    .venv/bin/swarm bench train [--worlds N] [--batch-size N] [--seconds S] [--bf16 | --no-bf16]
        [--enemy-thread | --no-enemy-thread] [--json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import time

TARGET_ROLLOUT_WORLD_STEPS_PER_S = 50_000.0
TARGET_LEARNER_SAMPLES_PER_S = 100_000.0
ROUNDS = 3


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of `swarm bench train` (on the bench parser; other targets ignore them). This module imports
    numpy and torch only when the bench runs, so the command line starts fast."""
    g = p.add_argument_group("train target")
    g.add_argument("--worlds", type=int, default=None, help="train: parallel worlds (default: FastTD3Config's)")
    g.add_argument("--batch-size", type=int, default=None, help="train: learner batch (default: FastTD3Config's)")
    g.add_argument("--seconds", type=float, default=45.0,
                   help="train: measuring time over all rounds and phases (setup and warm-up come on top)")
    g.add_argument("--rounds", type=int, default=ROUNDS, help="train: alternating rounds (medians are reported)")
    g.add_argument("--bf16", action=argparse.BooleanOptionalAction, default=None,
                   help="train: bfloat16 autocast in the learner and the rollout actor (default: FastTD3Config's)")
    g.add_argument("--threads", type=int, default=None, help="train: torch threads (default: FastTD3Config's)")
    g.add_argument("--enemy-thread", action=argparse.BooleanOptionalAction, default=None,
                   help="train: plan the enemy in a background thread during the updates (default: FastTD3Config's)")
    g.add_argument("--seed", type=int, default=0, help="train: seed of the worlds and the learner")


def _config(args):
    from policies.fast_td3 import FastTD3Config

    base = FastTD3Config()
    over = {"seed": getattr(args, "seed", 0), "learning_starts": 0}
    for name, field in (("worlds", "n_worlds"), ("batch_size", "batch_size"), ("bf16", "bf16"),
                        ("threads", "torch_threads"), ("enemy_thread", "enemy_thread")):
        value = getattr(args, name, None)
        if value is not None:
            over[field] = value
    return dataclasses.replace(base, **over)


def _timed(fn, seconds: float) -> tuple[int, float]:
    """Call fn() until `seconds` have passed (at least once); (calls, elapsed s)."""
    n, start = 0, time.perf_counter()
    while True:
        fn()
        n += 1
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return n, elapsed


def run_bench_train(args: argparse.Namespace | None = None, json_out: bool | None = None,
                    log=print) -> dict:
    import numpy as np
    import torch

    from policies.fast_td3 import Run
    from sim.env import BatchedPursuitEnv
    from sim.observe import ACTION_DIM

    args = args or argparse.Namespace()
    if json_out is None:
        json_out = bool(getattr(args, "json", False))
    say = (lambda s: None) if json_out else log
    cfg = _config(args)
    seconds = float(getattr(args, "seconds", 45.0))
    rounds = max(int(getattr(args, "rounds", ROUNDS)), 1)
    torch.set_num_threads(cfg.torch_threads)
    B = cfg.n_worlds

    run = Run(cfg)
    world_env = BatchedPursuitEnv(run.scenario, B, seed=np.random.SeedSequence([cfg.seed, 2]))
    world_env.reset()
    zeros = np.zeros((B, world_env.n_agents, ACTION_DIM))
    # warm-up: the n-step window fills and the replay holds at least one batch; the first updates allocate
    say(f"bench train: {B} worlds, batch {cfg.batch_size}, bf16 {cfg.bf16}, torch {cfg.torch_threads} thread(s), "
        f"{rounds} rounds over {seconds:.0f} s")
    while len(run.replay) < cfg.batch_size:
        run.collect()
    for _ in range(2):
        world_env.step(zeros)
        run.learner.update(run.replay.sample(run.rng_replay, cfg.batch_size))
    share = seconds / (4 * rounds)
    world_rates, rollout_rates, learner_rates, update_rates, sample_ms, loop_rates = [], [], [], [], [], []
    parts = {k: 0.0 for k in ("act", "enemy", "sim", "store")}
    collect_s, collect_calls = 0.0, 0
    for r in range(rounds):
        n, s = _timed(lambda: world_env.step(zeros), share)
        world_rates.append(n * B / s)
        before = {k: run.timers[k] for k in parts}
        n, s = _timed(run.collect, share)
        rollout_rates.append(n * B / s)
        collect_s += s
        collect_calls += n
        for k in parts:
            parts[k] += run.timers[k] - before[k]
        t_sample = [0.0]

        def learn_once():
            t0 = time.perf_counter()
            batch = run.replay.sample(run.rng_replay, cfg.batch_size)
            t_sample[0] += time.perf_counter() - t0
            run.learner.update(batch)

        n, s = _timed(learn_once, share)
        update_rates.append(n / s)
        learner_rates.append(n * cfg.batch_size / s)
        sample_ms.append(1e3 * t_sample[0] / n)

        def loop_once():                  # the training loop itself: one collect, then its updates
            run.collect()
            run.learn()

        n, s = _timed(loop_once, share)
        loop_rates.append(n * B / s)
        say(f"  round {r + 1}/{rounds}: world {world_rates[-1]:,.0f} world-steps/s | rollout {rollout_rates[-1]:,.0f}"
            f" world-steps/s | learner {learner_rates[-1]:,.0f} samples/s ({update_rates[-1]:.1f} updates/s)"
            f" | training loop {loop_rates[-1]:,.0f} world-steps/s")
    world = statistics.median(world_rates)
    rollout = statistics.median(rollout_rates)
    updates = statistics.median(update_rates)
    samples = updates * cfg.batch_size
    per_step_s = B / rollout + cfg.updates_per_step / updates        # one env step of all worlds + its updates
    figures = {
        "worlds": B, "batch_size": cfg.batch_size, "updates_per_step": cfg.updates_per_step, "bf16": cfg.bf16,
        "torch_threads": cfg.torch_threads, "rounds": rounds, "seconds": seconds,
        "critic_hidden": list(cfg.critic_hidden), "replay_rows": len(run.replay),
        "world_steps_per_s": world,
        "rollout_world_steps_per_s": rollout,
        "learner_updates_per_s": updates,
        "learner_samples_per_s": samples,
        "learner_sample_ms": statistics.median(sample_ms),
        "rollout_part_share": {k: v / max(collect_s, 1e-12) for k, v in parts.items()},
        "rollout_part_ms_per_step": {k: 1e3 * v / max(collect_calls, 1) for k, v in parts.items()},
        # what bounds the rollout: each part alone as world-steps/s, and the rollout were the enemy free
        "rollout_part_world_steps_per_s": {k: B * collect_calls / max(v, 1e-12) for k, v in parts.items()},
        "rollout_without_enemy_world_steps_per_s": B * collect_calls / max(collect_s - parts["enemy"], 1e-12),
        "ratio_rollout_to_world": rollout / world,
        "ratio_learner_samples_to_world": samples / world,
        "training_world_steps_per_s": B / per_step_s,                  # from the two figures above
        "training_samples_per_s": B / per_step_s * cfg.updates_per_step * cfg.batch_size / B,
        "loop_world_steps_per_s": statistics.median(loop_rates),       # measured: collect + learn, as training
        "loop_samples_per_s": statistics.median(loop_rates) * cfg.updates_per_step * cfg.batch_size / B,
        "enemy_thread": cfg.enemy_thread,
        "target_rollout_world_steps_per_s": TARGET_ROLLOUT_WORLD_STEPS_PER_S,
        "target_learner_samples_per_s": TARGET_LEARNER_SAMPLES_PER_S,
        "rollout_target_met": rollout >= TARGET_ROLLOUT_WORLD_STEPS_PER_S,
        "learner_target_met": samples >= TARGET_LEARNER_SAMPLES_PER_S,
        "rates": {"world": world_rates, "rollout": rollout_rates, "learner_samples": learner_rates,
                  "loop": loop_rates},
    }
    if json_out:
        print(json.dumps(figures, indent=2))
    else:
        _print(figures, log)
    return figures


def _print(f: dict, log) -> None:
    yes = lambda ok: "met" if ok else "NOT met"
    log(f"median of {f['rounds']} rounds ({f['worlds']} worlds, batch {f['batch_size']}, "
        f"{f['updates_per_step']} updates per env step, bf16 {f['bf16']}, torch {f['torch_threads']} thread(s))")
    log(f"  world alone (zero actions):  {f['world_steps_per_s']:10,.0f} world-steps/s   (reference, 1.00)")
    log(f"  rollout (as training):       {f['rollout_world_steps_per_s']:10,.0f} world-steps/s   "
        f"ratio {f['ratio_rollout_to_world']:.3f}   target {f['target_rollout_world_steps_per_s']:,.0f}: "
        f"{yes(f['rollout_target_met'])}")
    shares = ", ".join(f"{k} {v:.0%}" for k, v in f["rollout_part_share"].items())
    log(f"    time of a collect step: {shares}")
    alone = ", ".join(f"{k} {v:,.0f}" for k, v in f["rollout_part_world_steps_per_s"].items())
    log(f"    each part alone, world-steps/s: {alone}; the rollout without the enemy's policy: "
        f"{f['rollout_without_enemy_world_steps_per_s']:,.0f}")
    log(f"  learner (FastTD3.update):    {f['learner_samples_per_s']:10,.0f} samples/s       "
        f"ratio {f['ratio_learner_samples_to_world']:.3f}   target {f['target_learner_samples_per_s']:,.0f}: "
        f"{yes(f['learner_target_met'])}   ({f['learner_updates_per_s']:.1f} updates/s x {f['batch_size']}, "
        f"sampling {f['learner_sample_ms']:.2f} ms of each)")
    log(f"  training loop (collect + {f['updates_per_step']} updates, measured): {f['loop_world_steps_per_s']:,.0f} "
        f"world-steps/s, {f['loop_samples_per_s']:,.0f} samples/s (from the two figures above: "
        f"{f['training_world_steps_per_s']:,.0f} world-steps/s; enemy thread {f['enemy_thread']})")

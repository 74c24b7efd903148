"""The figures behind docs/SCALING.md: one generation's rollout in this process and on 1..N local Ray workers, the
learner's share of a generation, the per-world cost and what goes over the wire.

    .venv/bin/python -m swarm.bench.scaling [--config policies/pretrained/gm_td3.toml] [--workers 1 2]
        [--generations 3] [--json OUT]

Rollouts are timed after one warm-up generation per mode (Ray workers import torch and load the plan type on
their first task). The learner (TD3 updates, GA, MMD) is timed in this process once: it never leaves the driver.
"""

from __future__ import annotations

import argparse
import json
import pickle
import statistics
import time
from pathlib import Path

import numpy as np
import torch

from policies.config import TrainConfig
from policies.loader import PRETRAINED_DIR
from policies.rollout import fly, transfer_bytes
from policies.train import Trainer

DEFAULT_CONFIG = PRETRAINED_DIR / "gm_td3.toml"


def time_rollouts(cfg: TrainConfig, generations: int, pool=None) -> dict:
    """Mean rollout time of `generations` generations (after a warm-up one), with world-steps and bytes."""
    t = Trainer(cfg)
    t.pool = pool
    t.rollout()
    t.generation += 1
    times, steps, back = [], [], []
    for _ in range(generations):
        before = t.env_steps
        start = time.perf_counter()
        t.rollout()
        times.append(time.perf_counter() - start)
        steps.append(t.env_steps - before)
        back.append(t.last_rollout_bytes["transitions_back"])
        t.generation += 1
    plan = t.rollout_plan()
    return {"rollout_s": statistics.mean(times), "rollout_s_all": times, "worlds": plan.n_worlds,
            "world_steps": statistics.mean(steps), "transitions_back_bytes": statistics.mean(back),
            "plan_bytes": len(pickle.dumps(plan))}


def time_slices(cfg: TrainConfig, sizes: list[int]) -> dict:
    """Seconds to fly the first b worlds of a generation in one batched env, for each b: the cost of one worker's
    slice as a function of its size (batching makes a world cheaper in a bigger slice)."""
    t = Trainer(cfg)
    plan = t.rollout_plan()
    out = {}
    for b in sizes:
        start = time.perf_counter()
        part = fly(plan, np.arange(min(b, plan.n_worlds)))
        out[b] = {"s": time.perf_counter() - start, "world_steps": int(part["enemy_steps"].sum()),
                  "back_bytes": transfer_bytes(part)}
    return out


def time_learner(cfg: TrainConfig, generations: int) -> dict:
    """Mean `time/learn_s` of `run_generation` once the buffer is warm (TD3 updates, GA, MMD; in this process)."""
    t = Trainer(cfg)
    while len(t.replay) < max(cfg.warmup_transitions, cfg.td3.batch_size):
        t.run_generation()
    learn = [t.run_generation()["time/learn_s"] for _ in range(generations)]
    return {"learn_s": statistics.mean(learn), "learn_s_all": learn}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", type=Path, default=DEFAULT_CONFIG)
    p.add_argument("--workers", type=int, nargs="*", default=[1, 2])
    p.add_argument("--generations", type=int, default=3, help="timed generations per mode (at least 1)")
    p.add_argument("--learner-generations", type=int, default=1)
    p.add_argument("--slices", type=int, nargs="*", default=[1, 4, 9, 18, 36], help="slice sizes to time")
    p.add_argument("--json", type=Path)
    args = p.parse_args(argv)
    args.generations = max(args.generations, 1)
    cfg = TrainConfig.load(args.config)
    torch.set_num_threads(cfg.torch_threads)
    out = {"config": str(args.config), "date": time.strftime("%Y-%m-%d"), "modes": {}}
    if args.slices:
        out["slices"] = time_slices(cfg, args.slices)
        print("slices", json.dumps(out["slices"]), flush=True)
    out["modes"]["in-process"] = time_rollouts(cfg, args.generations)
    print("in-process", json.dumps(out["modes"]["in-process"]), flush=True)
    if args.workers:
        from policies.distributed import RayPool, import_ray

        ray = import_ray()
        ray.init(num_cpus=max(args.workers), include_dashboard=False, logging_level="WARNING")
        try:
            for n in args.workers:
                pool = RayPool.start(workers=n)
                try:
                    out["modes"][f"ray-{n}"] = time_rollouts(cfg, args.generations, pool)
                finally:
                    pool.close()
                print(f"ray-{n}", json.dumps(out["modes"][f"ray-{n}"]), flush=True)
        finally:
            ray.shutdown()
    if args.learner_generations:
        out["learner"] = time_learner(cfg, args.learner_generations)
        print("learner", json.dumps(out["learner"]), flush=True)
    if args.json:
        args.json.write_text(json.dumps(out, indent=2, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

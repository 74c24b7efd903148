"""Rollouts and evaluation episodes on a Ray cluster: the workers are Ray actors, the learner stays in the driver.

    pool = RayPool.start("auto", workers=16)        # join a running cluster (None: start one on this machine)
    train(cfg, out, pool=pool)                      # each generation's worlds split over the workers
    results = pool.run_episodes(cfg, pursuers, evader, episodes, seed, batch_size)
    pool.close()

Per generation the driver puts one `RolloutPlan` (all actors' weights and the generation's work items) in the
object store; each worker gets a slice of the worlds, flies it in one batched env (`policies.rollout.fly`) and
sends back bulk arrays (transitions, returns, outcomes); `merge` restores the single-worker order, so a run is the
same with any number of workers. Evaluation splits the episode range at multiples of the batch size, so each
worker flies exactly the batches one process would.

A worker that dies (its process killed, its node lost) is replaced by a new actor and its share of the work is
flown again; the pool says so through `log` and counts it in `last_replaced`. Ray is imported only here, and only
when a pool starts: install it with `pip install ".[ray]"`.
"""

from __future__ import annotations

import logging
import os
from typing import Any, Callable

import numpy as np
import torch

from sim.evaluate import run_episodes
from policies.rollout import RolloutPlan, fly, merge

INSTALL_HINT = 'Ray is not installed: pip install ".[ray]"'
MAX_REPLACEMENTS_PER_TASK = 3
START_TIMEOUT_S = 300.0      # for a new actor to come up (Ray waits for a free CPU; this waits no longer)


class RayMissing(ImportError):
    """`--ray` without Ray installed."""


def import_ray():
    """The `ray` module, with usage statistics off (nothing is sent anywhere), or `RayMissing`."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    try:
        import ray
    except ImportError:
        raise RayMissing(INSTALL_HINT) from None
    return ray


class RolloutWorker:
    """What one Ray actor runs: worlds of a generation, or a range of evaluation episodes."""

    def __init__(self, torch_threads: int = 1):
        torch.set_num_threads(torch_threads)

    def pid(self) -> int:
        return os.getpid()

    def fly(self, plan: RolloutPlan, ids: np.ndarray) -> dict[str, np.ndarray]:
        return fly(plan, ids)

    def episodes(self, job: dict, first: int, count: int) -> dict[str, np.ndarray]:
        return run_episodes(job["cfg"], job["pursuers"], job["evader"], count, job["seed"],
                            batch_size=job["batch_size"], first=first)


class RayPool:
    """N `RolloutWorker` actors on a Ray cluster, replaced when they die."""

    def __init__(self, ray: Any, workers: int, log: Callable[[str], None], torch_threads: int, owns_cluster: bool):
        self.ray, self.log, self.torch_threads, self.owns_cluster = ray, log, torch_threads, owns_cluster
        self._remote = ray.remote(num_cpus=1, max_restarts=0)(RolloutWorker)
        self.workers = [self._spawn() for _ in range(workers)]
        self.pids = self._get([w.pid.remote() for w in self.workers], f"{workers} workers")
        self.last_replaced = 0      # workers replaced during the last `fly` / `run_episodes`
        self.replaced = 0           # in all
        self.after_submit: Callable[["RayPool"], None] | None = None   # called once work is out (tests kill here)

    @classmethod
    def start(cls, address: str | None = None, workers: int | None = None, log: Callable[[str], None] = print,
              torch_threads: int = 1, **init_kwargs: Any) -> "RayPool":
        """Connect to the cluster at `address` ("auto": the one `ray start` runs here), or start a local one
        (None); `workers` actors, one CPU each (default: every CPU of the cluster). A Ray session already
        initialised in this process is used as it is."""
        ray = import_ray()
        owns = not ray.is_initialized()
        if owns:
            kwargs = {"include_dashboard": False, "logging_level": logging.WARNING, **init_kwargs}
            if address is None:
                ray.init(num_cpus=max(workers or 0, os.cpu_count() or 1), **kwargs)
            else:
                ray.init(address=address, **kwargs)
        cpus = int(ray.cluster_resources().get("CPU", 0))
        n = workers or max(cpus, 1)
        if n < 1 or n > cpus:
            if owns:
                ray.shutdown()
            raise ValueError(f"workers = {n}: the cluster has {cpus} CPUs (one worker per CPU)")
        return cls(ray, n, log, torch_threads, owns)

    @property
    def n_workers(self) -> int:
        return len(self.workers)

    def fly(self, plan: RolloutPlan) -> dict[str, np.ndarray]:
        """One generation's rollout: the worlds in one contiguous slice per worker, merged in canonical order."""
        ref = self.ray.put(plan)
        slices = [s for s in np.array_split(np.arange(plan.n_worlds), self.n_workers) if len(s)]
        parts = self._map("fly", ref, [(s,) for s in slices], f"generation {plan.generation + 1}")
        return merge(parts)

    def run_episodes(self, cfg, pursuers, evader, episodes: int, seed: int, batch_size: int = 500,
                     progress: Callable[[int], None] | None = None) -> dict[str, np.ndarray]:
        """`sim.evaluate.run_episodes` with its batches spread over the workers: the same arrays (a fixed team
        size is the config's, ScenarioConfig.with_team_size)."""
        job = self.ray.put({"cfg": cfg, "pursuers": pursuers, "evader": evader, "seed": seed,
                            "batch_size": batch_size})
        items = [(first, min(batch_size, episodes - first)) for first in range(0, episodes, batch_size)]
        done = progress and (lambda args: progress(args[1]))
        parts = self._map("episodes", job, items, f"evaluation (seed {seed})", done)
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}

    def close(self) -> None:
        for w in self.workers:
            self.ray.kill(w)
        self.workers = []
        if self.owns_cluster:
            self.ray.shutdown()

    # -- scheduling: Ray places the actors and moves the data; this only hands out work items in order -------
    def _map(self, method: str, ref: Any, items: list[tuple], what: str,
             on_done: Callable[[tuple], None] | None = None) -> list:
        """Results of `worker.method(ref, *item)` for every item, in item order. Each idle worker takes the next
        item; the item of a worker that died goes to its replacement."""
        ray = self.ray
        results: list = [None] * len(items)
        queue = list(range(len(items)))
        pending: dict = {}
        tries = [0] * len(items)
        self.last_replaced = 0

        def submit(w: int) -> None:
            if queue:
                i = queue.pop(0)
                pending[getattr(self.workers[w], method).remote(ref, *items[i])] = (i, w)

        for w in range(min(self.n_workers, len(items))):
            submit(w)
        if self.after_submit is not None:
            self.after_submit(self)
        while pending:
            (ready,), _ = ray.wait(list(pending), num_returns=1)
            i, w = pending.pop(ready)
            try:
                results[i] = ray.get(ready)
            except ray.exceptions.RayActorError as err:
                tries[i] += 1
                if tries[i] > MAX_REPLACEMENTS_PER_TASK:
                    raise RuntimeError(f"{what}: work item {i} lost {tries[i]} workers; giving up") from err
                self._replace(w, what, type(err).__name__)
                queue.insert(0, i)
            else:
                if on_done:
                    on_done(items[i])
            submit(w)
        return results

    def _replace(self, w: int, what: str, why: str) -> None:
        old_pid = self.pids[w]
        self.ray.kill(self.workers[w])
        self.workers[w] = self._spawn()
        self.pids[w] = self._get(self.workers[w].pid.remote(), "a replacement worker")
        self.last_replaced += 1
        self.replaced += 1
        self.log(f"ray: worker {w} (pid {old_pid}) died during {what} ({why}); replaced by pid {self.pids[w]}, "
                 f"its share of the work is flown again")

    def _spawn(self):
        return self._remote.remote(self.torch_threads)

    def _get(self, refs, what: str):
        try:
            return self.ray.get(refs, timeout=START_TIMEOUT_S)
        except self.ray.exceptions.GetTimeoutError:
            raise RuntimeError(f"ray: {what} did not start within {START_TIMEOUT_S:.0f} s (no free CPU in the "
                               f"cluster?)") from None

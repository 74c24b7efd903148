"""`swarm bench rollout`: what batch invariance costs. One generation of the shipped GM-TD3 config flown with the
batch-invariant actor forward (`policies.networks.RowwiseForward`, fixed-shape products) and, as the reference in
the same run, with the shape-dependent forward it replaced (each actor's rows padded to one block and multiplied in
one product whose row count follows the batch). World-steps per second of each, alternating, and their ratio.

    .venv/bin/swarm bench rollout [--json]
"""

from __future__ import annotations

import json
import statistics
import time
from contextlib import contextmanager

import numpy as np
import torch

from policies.loader import PRETRAINED_DIR

CONFIG = PRETRAINED_DIR / "gm_td3.toml"
ROUNDS = 5
FORWARD_REPEATS = 200   # forward passes per timing of the forward alone


class ShapeDependentForward:
    """The forward rollouts used before `RowwiseForward` (the reference): the rows of each actor padded to one
    block as long as the largest group, one `baddbmm` per layer over the blocks. Same interface."""

    def __init__(self, layers, row_actor):
        from policies.networks import stacked_layers_forward
        self._forward = stacked_layers_forward
        row_actor = np.asarray(row_actor, np.int64)
        n_actors = layers[0][0].shape[0]
        self.n = len(row_actor)
        self.rows = np.flatnonzero((row_actor >= 0) & (row_actor < n_actors))
        present = np.unique(row_actor[self.rows])
        slot = np.searchsorted(present, row_actor[self.rows])
        pos = np.zeros(len(self.rows), np.int64)
        for k in range(len(present)):
            sel = slot == k
            pos[sel] = np.arange(sel.sum())
        self.slot, self.pos = torch.from_numpy(slot), torch.from_numpy(pos)
        self.block = (len(present), max(int(pos.max(initial=0)) + 1, 2), layers[0][0].shape[1])
        index = torch.from_numpy(present)
        self.layers = [(w[index].contiguous(), b[index].contiguous()) for w, b in layers]
        self.out_dim = layers[-1][0].shape[2]

    def __call__(self, obs):
        out = np.zeros((self.n, self.out_dim), np.float32)
        if len(self.rows):
            x = torch.zeros(self.block)
            x[self.slot, self.pos] = torch.as_tensor(obs[self.rows])
            with torch.no_grad():
                out[self.rows] = self._forward(self.layers, x)[self.slot, self.pos].numpy()
        return out


@contextmanager
def _forward(kind):
    import policies.rollout as rollout
    saved = rollout.RowwiseForward
    rollout.RowwiseForward = kind
    try:
        yield
    finally:
        rollout.RowwiseForward = saved


def run_bench_rollout(json_out: bool = False) -> dict:
    from policies.config import TrainConfig
    from policies.networks import RowwiseForward
    from policies.rollout import fly
    from policies.train import Trainer

    torch.set_num_threads(1)           # as in training: the learner's thread count
    plan = Trainer(TrainConfig.load(CONFIG)).rollout_plan()
    ids = np.arange(plan.n_worlds)
    rates = {"invariant": [], "reference": []}
    for _ in range(ROUNDS):            # alternate, so drifting machine load hits both alike
        for name, kind in (("reference", ShapeDependentForward), ("invariant", RowwiseForward)):
            with _forward(kind):
                start = time.perf_counter()
                part = fly(plan, ids)
                seconds = time.perf_counter() - start
            rates[name].append(int(part["enemy_steps"].sum()) / seconds)
    # the forward alone, on this generation's pursuer rows (one step's observations), alternating likewise
    from policies.networks import ActorLayout, unflatten
    from sim.observe import ACTION_DIM, OBS_DIM
    U = plan.scenario.n_pursuer_slots
    layers = unflatten(plan.actors, ActorLayout(OBS_DIM, ACTION_DIM))
    row_actor = np.repeat(plan.group, U)
    obs = np.random.default_rng(0).standard_normal((len(row_actor), OBS_DIM)).astype(np.float32)
    forward_s = {"invariant": [], "reference": []}
    for _ in range(ROUNDS):
        for name, kind in (("reference", ShapeDependentForward), ("invariant", RowwiseForward)):
            forward = kind(layers, row_actor)
            start = time.perf_counter()
            for _ in range(FORWARD_REPEATS):
                forward(obs)
            forward_s[name].append((time.perf_counter() - start) / FORWARD_REPEATS)
    figures = {"worlds": plan.n_worlds, "rounds": ROUNDS, "rows": len(row_actor),
               "invariant_forward_ms": 1e3 * statistics.median(forward_s["invariant"]),
               "reference_forward_ms": 1e3 * statistics.median(forward_s["reference"]),
               "invariant_world_steps_per_s": statistics.median(rates["invariant"]),
               "reference_world_steps_per_s": statistics.median(rates["reference"])}
    figures["ratio_invariant_to_reference"] = (figures["invariant_world_steps_per_s"]
                                               / figures["reference_world_steps_per_s"])
    figures["forward_time_ratio_invariant_to_reference"] = (figures["invariant_forward_ms"]
                                                            / figures["reference_forward_ms"])
    if json_out:
        print(json.dumps(figures, indent=2))
    else:
        print(f"one generation of {CONFIG.name} ({plan.n_worlds} worlds), median of {ROUNDS} rounds, torch 1 thread")
        print(f"  batch-invariant forward (RowwiseForward): {figures['invariant_world_steps_per_s']:9.0f} world-steps/s")
        print(f"  shape-dependent forward (reference):      {figures['reference_world_steps_per_s']:9.0f} world-steps/s")
        print(f"  ratio invariant / reference:              {figures['ratio_invariant_to_reference']:9.2f}")
        print(f"the actor forward alone on one step's {figures['rows']} pursuer rows, median of {ROUNDS} x "
              f"{FORWARD_REPEATS} passes")
        print(f"  batch-invariant: {figures['invariant_forward_ms']:.3f} ms, reference: "
              f"{figures['reference_forward_ms']:.3f} ms, time ratio {figures['forward_time_ratio_invariant_to_reference']:.2f}")
    return figures

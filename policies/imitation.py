"""Behaviour cloning of the scripted pursuit into an actor (DAgger), the warm start of a training run.

Not in the paper (project choice). Learning from scratch in this world finds the PA guard but not the capture in
a 30-minute budget (docs/RESULTS.md, "Learning"), so the shipped policy starts from an actor that imitates the
scripted guard-and-intercept pursuit (`policies.scripted.pursuers`) on the same observations the learned policy
flies on (`sim.observe`), and GM-TD3 improves on it from there.

DAgger (Ross et al., 2011): round 0 flies the expert; round k > 0 flies the current actor in a fraction
1 - expert_fraction ** k of the worlds and the expert in the rest, and every visited pursuer state is labelled
with the expert's action (tanh units, the actor's output space). The actor is fitted by mean squared error on
the aggregate of all rounds. Worlds cycle through `speed_ratios` so one actor covers them all.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import torch

from sim.config import ScenarioConfig
from sim.env import BatchedPursuitEnv
from sim.observe import ACTION_DIM, OBS_DIM
from sim.world import Outcome
from policies import scripted
from policies.head import action_scale, actor_action
from policies.networks import Actor


@dataclass(frozen=True)
class ImitationConfig:
    rounds: int = 4                   # DAgger rounds (round 0: the expert flies)
    worlds_per_ratio: int = 48        # episodes per speed ratio per round
    speed_ratios: tuple = (1.4, 2.0, 3.0, 4.0)
    expert_fraction: float = 0.5      # round k: the expert flies this ** k of the worlds
    epochs: int = 3                   # passes over the aggregate data set per round
    batch_size: int = 1024
    lr: float = 1e-3
    max_samples: int = 2_000_000      # the aggregate keeps the newest this many pursuer states
    seed: int = 0


@dataclass
class ImitationReport:
    samples: int = 0
    rounds: list = field(default_factory=list)   # per round: loss, learner capture rate, samples


def _rollout(actor: Actor, cfg: ScenarioConfig, n_worlds: int, learner_share: float, seed: list[int],
             evader: Callable) -> tuple[np.ndarray, np.ndarray, float]:
    """(pursuer observations [N, D], expert labels [N, 2] in tanh units, capture rate of the learner worlds)."""
    rng = np.random.default_rng(seed)
    env = BatchedPursuitEnv(cfg, n_worlds, auto_reset=False)
    obs = env.reset(seed=int(rng.integers(2 ** 63)))
    U = cfg.n_pursuer_slots
    learner = rng.random(n_worlds) < learner_share                    # [B] worlds the actor flies
    scale = action_scale(cfg)
    xs, ys = [], []
    while True:
        world = env.world.read_only()
        label = np.clip(scripted.pursuers(world, cfg)[:, :U] / scale, -1.0, 1.0).astype(np.float32)
        act = np.zeros((n_worlds, U + 1, ACTION_DIM))
        act[:, :U] = label * scale
        if learner.any():
            with torch.no_grad():
                mine = actor(torch.from_numpy(obs[learner, :U])).numpy().astype(np.float64)
            act[learner, :U] = actor_action(mine, scale).action
        act[:, U] = evader(world, cfg)[:, -1]
        alive = world.alive[:, :U] & ~world.done[:, None]
        xs.append(obs[:, :U][alive])
        ys.append(label[alive])
        obs, _, _, _, info = env.step(act)
        if info["done"].all():
            break
    captured = env.world.outcome == Outcome.CAPTURED
    rate = float(captured[learner].mean()) if learner.any() else float("nan")
    return np.concatenate(xs), np.concatenate(ys), rate


def fit(actor: Actor, x: np.ndarray, y: np.ndarray, cfg: ImitationConfig, gen: torch.Generator,
        opt: torch.optim.Optimizer) -> float:
    """`cfg.epochs` passes of minibatch MSE; returns the last epoch's mean loss."""
    xt, yt = torch.from_numpy(x), torch.from_numpy(y)
    loss_sum, n = 0.0, 0
    for _ in range(cfg.epochs):
        perm = torch.randperm(len(xt), generator=gen)
        loss_sum, n = 0.0, 0
        for i in range(0, len(perm), cfg.batch_size):
            idx = perm[i:i + cfg.batch_size]
            loss = torch.nn.functional.mse_loss(actor(xt[idx]), yt[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            loss_sum += loss.item() * len(idx)
            n += len(idx)
    return loss_sum / max(n, 1)


def imitate(scenario: ScenarioConfig, cfg: ImitationConfig = ImitationConfig(), actor: Actor | None = None,
            evader: Callable = scripted.evader, progress: Callable[[dict], None] | None = None
            ) -> tuple[Actor, ImitationReport]:
    """An actor that imitates `policies.scripted.pursuers` (DAgger against `evader`), and what happened."""
    gen = torch.Generator().manual_seed(cfg.seed)
    actor = actor if actor is not None else Actor(OBS_DIM, ACTION_DIM, gen)
    actor.train()
    opt = torch.optim.Adam(actor.parameters(), lr=cfg.lr)
    data_x: list[np.ndarray] = []
    data_y: list[np.ndarray] = []
    report = ImitationReport()
    for r in range(cfg.rounds):
        share = 0.0 if r == 0 else 1.0 - cfg.expert_fraction ** r
        rates = []
        for j, ratio in enumerate(cfg.speed_ratios):
            sc = scenario.replace(speed_ratio=ratio)
            actor.eval()
            x, y, rate = _rollout(actor, sc, cfg.worlds_per_ratio, share, seed=[cfg.seed, r, j],
                                  evader=evader)
            actor.train()
            data_x.append(x)
            data_y.append(y)
            rates.append(rate)
        x, y = np.concatenate(data_x), np.concatenate(data_y)
        if len(x) > cfg.max_samples:
            x, y = x[-cfg.max_samples:], y[-cfg.max_samples:]
        loss = fit(actor, x, y, cfg, gen, opt)
        row = {"round": r, "samples": int(len(x)), "loss": loss,
               "learner_captured": float(np.nanmean(rates)) if share > 0 else None}
        report.rounds.append(row)
        report.samples = int(len(x))
        if progress is not None:
            progress(row)
    actor.eval()
    return actor, report

"""Evaluation: many episodes at once in one batched world, and their statistics with Wilson intervals.

Episode i of a run with seed S is drawn from `np.random.default_rng([S, i])`, so an episode is the same whatever
the batch size, and seed ranges used for training and for evaluation cannot overlap by accident when they differ.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

from sim.air import AirRanges, AirState, episode_generators
from sim.config import ScenarioConfig
from sim.policy import Policy, combine
from sim.scenario import sample_worlds
from sim.step import step
from sim.world import Outcome, World


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95% Wilson score interval for a binomial proportion."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def episode_worlds(cfg: ScenarioConfig, seed: int, first: int, count: int) -> World:
    """Worlds of episodes first..first+count-1 of seed `seed`, one generator each (a fixed team size is the
    scenario's: `cfg.with_team_size(n)`)."""
    return World.concat([sample_worlds(cfg, np.random.default_rng([seed, i]), 1)
                         for i in range(first, first + count)])


@dataclass
class Rate:
    count: int
    episodes: int
    rate: float
    ci95: tuple[float, float]

    @classmethod
    def of(cls, count: int, episodes: int) -> "Rate":
        return cls(int(count), int(episodes), count / max(episodes, 1), wilson_interval(int(count), int(episodes)))

    def __str__(self) -> str:
        lo, hi = self.ci95
        return f"{100 * self.rate:5.1f}% [{100 * lo:5.1f}, {100 * hi:5.1f}] ({self.count}/{self.episodes})"


@dataclass
class EvalReport:
    episodes: int
    seed: int
    success: Rate                 # captured before breach or time limit
    defended: Rate                # no breach by the end (captured, timed out, or the enemy was lost)
    breach: Rate
    timeout: Rate
    evader_lost: Rate
    mean_time_to_capture_s: float | None
    mean_pursuers_lost: float
    by_team_size: dict[int, dict] = field(default_factory=dict)
    config: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


def run_episodes(cfg: ScenarioConfig, pursuers: Policy, evader: Policy, episodes: int, seed: int,
                 batch_size: int = 500,
                 progress: Callable[[int], None] | None = None, first: int = 0, *,
                 air: AirRanges | None = None) -> dict[str, np.ndarray]:
    """Fly episodes first..first+episodes-1 to their end, `batch_size` at a time; returns per-episode outcome,
    steps, team size and losses (so a range split at multiples of `batch_size` and concatenated equals the
    whole range flown at once). With `air` the pursuers fly in the imperfect world of `sim.air` (each episode
    draws its conditions from the ranges, and its noise, from its own generator)."""
    if air is not None and not air.active:
        air = None
    if air is not None:
        air.check(cfg)
    outcome = np.zeros(episodes, np.int8)
    steps = np.zeros(episodes, np.int64)
    n_start = np.zeros(episodes, np.int64)
    lost = np.zeros(episodes, np.int64)
    for start in range(0, episodes, batch_size):
        count = min(batch_size, episodes - start)
        world = episode_worlds(cfg, seed, first + start, count)
        rows = np.arange(start, start + count)          # row of each world still flying (episode first + row)
        n_start[rows] = world.alive[:, :-1].sum(axis=1)
        sky = None if air is None else AirState.draw(air, episode_generators(seed, first + rows), world.n_agents)
        while len(rows):
            view = world.read_only()
            if sky is None:
                world, _ = step(world, combine(view, cfg, pursuers, evader), cfg)
            else:
                seen = sky.perceive(view, cfg).read_only()
                actions = sky.command(view, seen, combine(view, cfg, pursuers, evader, seen), cfg)
                world = sky.drift(view, step(world, actions, cfg)[0], cfg)
            done = world.done
            if done.any():  # record finished episodes and fly on with the rest only
                ended = rows[done]
                outcome[ended] = world.outcome[done]
                steps[ended] = world.step[done]
                lost[ended] = n_start[ended] - world.alive[done, :-1].sum(axis=1)
                keep = np.flatnonzero(~done)
                rows = rows[keep]
                if len(rows):
                    world = world.index(keep)
                    sky = None if sky is None else sky.index(keep)
                if progress:
                    progress(len(ended))
    out = {"outcome": outcome, "steps": steps, "n_pursuers": n_start, "lost": lost}
    return out


def summarise(cfg: ScenarioConfig, results: dict[str, np.ndarray], seed: int) -> EvalReport:
    outcome = results["outcome"]

    def rates(sel: np.ndarray) -> dict:
        n = int(sel.sum())
        o = outcome[sel]
        captured = o == Outcome.CAPTURED
        t = results["steps"][sel][captured] * cfg.dt_s
        return {
            "episodes": n,
            "success": Rate.of(captured.sum(), n),
            "defended": Rate.of((o != Outcome.BREACHED).sum(), n),
            "breach": Rate.of((o == Outcome.BREACHED).sum(), n),
            "timeout": Rate.of((o == Outcome.TIMEOUT).sum(), n),
            "evader_lost": Rate.of((o == Outcome.EVADER_LOST).sum(), n),
            "mean_time_to_capture_s": float(t.mean()) if len(t) else None,
            "mean_pursuers_lost": float(results["lost"][sel].mean()) if n else 0.0,
        }

    everything = rates(np.ones(len(outcome), bool))
    everything.pop("episodes")
    by_size = {}
    for size in np.unique(results["n_pursuers"]):
        r = rates(results["n_pursuers"] == size)
        by_size[int(size)] = {k: (asdict(v) if isinstance(v, Rate) else v) for k, v in r.items()}
    return EvalReport(episodes=len(outcome), seed=seed, by_team_size=by_size, config=cfg.to_dict(), **everything)


def paired_capture(captured_a: np.ndarray, captured_b: np.ndarray) -> dict:
    """Two pursuits flown on the same episodes: how often both, only one or neither captured, and the exact
    two-sided McNemar p-value (binomial test on the episodes where exactly one captured). Paired counts tell two
    close policies apart on far fewer episodes than two independent Wilson intervals."""
    a, b = np.asarray(captured_a, bool), np.asarray(captured_b, bool)
    if a.shape != b.shape:
        raise ValueError(f"paired outcomes need the same episodes: {a.shape} vs {b.shape}")
    only_a, only_b = int((a & ~b).sum()), int((~a & b).sum())
    n, k = only_a + only_b, min(only_a, only_b)
    p = min(1.0, 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n) if n else 1.0
    return {"episodes": int(a.size), "both": int((a & b).sum()), "only_a": only_a, "only_b": only_b,
            "neither": int((~a & ~b).sum()), "mcnemar_p": float(p)}


def paired_capture_over_seeds(captured_a: np.ndarray, captured_b: np.ndarray) -> dict:
    """Two pursuits flown on the same N episodes, each by one or more runs (seeds): [S_a, N] and [S_b, N] flags.
    The runs of one pursuit share the episodes, so their flags are not independent samples: pooling them into one
    McNemar test would overstate the significance. The test here is exact and stratified by episode: under the
    null hypothesis the S_a + S_b runs are exchangeable on each episode, so of its c captures the number that fall
    to a is hypergeometric (S_a + S_b runs, c captures, S_a drawn); the statistic is a's captures summed over the
    episodes, its null distribution the convolution of those, and p the two-sided tail (twice the smaller, at most
    1). With one run each it is McNemar's exact test (`paired_capture`). Also returned: the episodes on which a's
    capture rate over its runs is above b's (`ahead_a`) and below (`ahead_b`)."""
    a = np.atleast_2d(np.asarray(captured_a, bool))
    b = np.atleast_2d(np.asarray(captured_b, bool))
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"paired outcomes need the same episodes: {a.shape[1]} vs {b.shape[1]}")
    n_a, n_b = a.shape[0], b.shape[0]
    diff = a.mean(axis=0) - b.mean(axis=0)
    null = np.ones(1)                                   # P(a's captures so far = k), k = 0, 1, ...
    for c in (a.sum(axis=0) + b.sum(axis=0)).tolist():
        if 0 < c < n_a + n_b:                            # an episode all or none captured says nothing
            k = np.arange(min(c, n_a) + 1)
            pmf = np.array([math.comb(n_a, i) * math.comb(n_b, c - i) for i in k], float) / math.comb(n_a + n_b, c)
            null = np.convolve(null, pmf)
    offset = int(sum(min(c, n_a) for c in (a.sum(axis=0) + b.sum(axis=0)).tolist() if c == n_a + n_b))
    x = int(a.sum()) - offset                             # a's captures on the informative episodes
    p = min(1.0, 2 * min(null[:x + 1].sum(), null[x:].sum())) if len(null) > 1 else 1.0
    return {"episodes": int(a.shape[1]), "runs_a": int(n_a), "runs_b": int(n_b),
            "ahead_a": int((diff > 0).sum()), "ahead_b": int((diff < 0).sum()), "p": float(p)}


def evaluate(cfg: ScenarioConfig, pursuers: Policy, evader: Policy, episodes: int, seed: int,
             batch_size: int = 500,
             progress: Callable[[int], None] | None = None, *, air: AirRanges | None = None) -> EvalReport:
    results = run_episodes(cfg, pursuers, evader, episodes, seed, batch_size, progress, air=air)
    return summarise(cfg, results, seed)

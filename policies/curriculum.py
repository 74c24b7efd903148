"""A curriculum over the enemy's speed ratio and strength, advanced by the held-out capture rate (not in the paper;
the project's choice for learning from scratch, in the spirit of Narvekar et al. 2020's survey of RL curricula).

A stage is (speed ratio, share of worlds whose enemy is the weak `direct_evader`, share of worlds against the
suite's planning and feinting attackers, half each; the rest fly the scripted enemy of `policies.scripted`); which
world flies which is `policies.training_enemies`. The learner trains on the current stage; after each held-out
evaluation on that stage it calls `Curriculum.record(capture_rate)`, and the curriculum moves to the next stage
once the rate has reached `threshold` in `patience` evaluations in a row. The last stage is kept for good.

The speed ratio is a scenario field (`ScenarioConfig.speed_ratio`: enemy max speed = ratio x pursuer max speed), read
by `sim.step` for the speed limits, by the scripted enemy and by the guard posts in the observation, so a new stage
takes effect by giving the batched env `scenario.replace(speed_ratio=...)`; worlds in flight carry on under it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.config import ScenarioConfig
from sim.policy import steer
from sim.world import World


@dataclass(frozen=True)
class Stage:
    speed_ratio: float          # enemy max speed / pursuer max speed
    direct_share: float = 0.0   # share of worlds flown against `direct_evader`
    strong_share: float = 0.0   # share flown against the planning and feinting attackers, half each
                                # (the rest: the scripted enemy)

    def __post_init__(self) -> None:
        for name in ("direct_share", "strong_share"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} = {getattr(self, name)}: must be in [0, 1]")
        if self.direct_share + self.strong_share > 1.0 + 1e-9:
            raise ValueError(f"direct_share + strong_share = {self.direct_share + self.strong_share}: "
                             "must be at most 1")

    def scenario(self, base: ScenarioConfig) -> ScenarioConfig:
        return base.replace(speed_ratio=self.speed_ratio)


def ratio_ladder(start: float, stop: float, step: float, direct_shares: tuple[float, ...] = (),
                 strong_shares: tuple[float, ...] = ()) -> tuple[Stage, ...]:
    """Stages start, start+step, ..., stop (stop included), the first ones preceded by stages at `start` with each
    of `direct_shares` (e.g. (0.5,): half the worlds against the weak enemy before the scripted one alone). With
    `strong_shares`, the scripted stage at `start` is followed by stages at `start` with each share of worlds
    against the planning and feinting attackers, and every later ratio keeps the last share (e.g. (0.25, 0.5):
    the scripted enemy alone, then a quarter and then half of the worlds against the attackers, then the ratios)."""
    n = int(round((stop - start) / step)) if stop > start else 0
    ratios = [round(start + k * step, 6) for k in range(n + 1)]
    if ratios[-1] < stop - 1e-9:
        ratios.append(stop)
    strong = tuple(strong_shares)
    last = strong[-1] if strong else 0.0
    return (tuple(Stage(start, s) for s in direct_shares) + (Stage(start),)
            + tuple(Stage(start, 0.0, s) for s in strong) + tuple(Stage(r, 0.0, last) for r in ratios[1:]))


class Curriculum:
    """Which stage the learner trains on, and the rule that advances it."""

    def __init__(self, stages: tuple[Stage, ...], threshold: float, patience: int = 1):
        if not stages:
            raise ValueError("a curriculum needs at least one stage")
        if patience < 1:
            raise ValueError(f"patience = {patience}: must be at least 1")
        self.stages, self.threshold, self.patience = tuple(stages), float(threshold), int(patience)
        self.index = 0
        self.passed = 0          # evaluations in a row at or above the threshold on the current stage

    @property
    def stage(self) -> Stage:
        return self.stages[self.index]

    @property
    def final(self) -> bool:
        return self.index == len(self.stages) - 1

    def record(self, capture_rate: float) -> bool:
        """Note one held-out capture rate on the current stage; True when this moved the curriculum on."""
        self.passed = self.passed + 1 if capture_rate >= self.threshold else 0
        if self.passed >= self.patience and not self.final:
            self.index += 1
            self.passed = 0
            return True
        return False

    def state_dict(self) -> dict:
        return {"index": self.index, "passed": self.passed}

    def load_state_dict(self, state: dict) -> None:
        self.index, self.passed = int(state["index"]), int(state["passed"])


def direct_evader(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """[B, A, 2] the weak enemy: straight at the PA centre at full speed, no evasion (only the last row counts)."""
    to_pa = world.pa_center_m - world.pos_m[:, -1]
    heading = np.zeros(world.heading_rad.shape)
    heading[:, -1] = np.arctan2(to_pa[:, 1], to_pa[:, 0])
    speed = np.zeros(world.speed_m_s.shape)
    speed[:, -1] = cfg.evader_speed_max_m_s
    return steer(world, cfg, heading, speed)

"""Which enemy each training world flies: the enemy-strength half of the curriculum (`policies.curriculum.Stage`).

Four kinds, weakest first:
- `direct`: `policies.curriculum.direct_evader`, straight at the PA centre, no evasion;
- `scripted`: `policies.scripted.evader`, circles outside the guard ring and presses late;
- `planning`, `feinting`: the suite's attackers (`policies.enemies`), which pick the approach the pursuers cannot
  cover in time (the feinting one after threatening the other side). They are the suite's worst members for every
  pursuit we have, so a learner that never meets them cannot be expected to beat them.

A stage says what share of worlds flies `direct` (`direct_share`) and what share the two attackers
(`strong_share`, half each); the rest fly `scripted`. Training draws each world's kind when its episode starts, with
one uniform number per world (`draw_kinds`), so a stage without attackers draws exactly what it drew before they
existed; held-out evaluations split their episodes in fixed blocks (`heldout_kinds`).

`TrainingEnemies` flies a batch of mixed worlds. The attackers keep a plan per episode (`policies.enemies.memory`,
recognised by the episode's constants, not its row), so one instance serves a run from start to end, and a second
call on the same step (a stale background plan) gives the same answer.
"""

from __future__ import annotations

import numpy as np

from policies import scripted
from policies.curriculum import direct_evader
from policies.enemies import ATTACKERS
from sim.config import ScenarioConfig
from sim.observe import ACTION_DIM
from sim.world import World

SCRIPTED, DIRECT, PLANNING, FEINTING = 0, 1, 2, 3
KIND_NAMES = {SCRIPTED: "scripted", DIRECT: "direct", PLANNING: "planning", FEINTING: "feinting"}


def draw_kinds(rng: np.random.Generator, k: int, direct_share: float, strong_share: float) -> np.ndarray:
    """[k] int8 kinds for k new episodes: u < direct_share direct, then strong_share / 2 planning, strong_share / 2
    feinting, the rest scripted (u: one uniform in [0, 1) per world)."""
    u = rng.random(k)
    kinds = np.full(k, SCRIPTED, np.int8)
    kinds[u < direct_share] = DIRECT
    strong = (u >= direct_share) & (u < direct_share + strong_share)
    kinds[strong & (u < direct_share + strong_share / 2)] = PLANNING
    kinds[strong & (u >= direct_share + strong_share / 2)] = FEINTING
    return kinds


def heldout_kinds(episodes: int, direct_share: float, strong_share: float) -> np.ndarray:
    """[episodes] int8: the first round(direct_share x n) episodes direct, the next round(strong_share x n)
    alternately planning and feinting (planning first), the rest scripted."""
    n_direct = int(round(direct_share * episodes))
    n_strong = min(int(round(strong_share * episodes)), episodes - n_direct)
    kinds = np.full(episodes, SCRIPTED, np.int8)
    kinds[:n_direct] = DIRECT
    kinds[n_direct:n_direct + n_strong] = np.where(np.arange(n_strong) % 2 == 0, PLANNING, FEINTING)
    return kinds


class TrainingEnemies:
    """`enemies(world, cfg, kinds) -> [B, ACTION_DIM]`: each world's enemy action (accel, heading rate) by its kind."""

    def __init__(self):
        self.attackers = {PLANNING: ATTACKERS["planning"](), FEINTING: ATTACKERS["feinting"]()}

    def __call__(self, world: World, cfg: ScenarioConfig, kinds: np.ndarray) -> np.ndarray:
        kinds = np.asarray(kinds)
        out = np.empty((world.batch_size, ACTION_DIM))
        for kind in np.unique(kinds):
            rows = np.flatnonzero(kinds == kind)
            sub = world if len(rows) == world.batch_size else world.index(rows)
            if kind == DIRECT:
                out[rows] = direct_evader(sub, cfg)[:, -1]
            elif kind == SCRIPTED:
                out[rows] = scripted.evader(sub.read_only(), cfg)[:, -1]
            else:
                out[rows] = self.attackers[int(kind)](sub.read_only(), cfg)[:, -1]
        return out

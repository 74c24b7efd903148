"""The feinting attacker: it threatens one side of the PA, and when the pursuers shift to cover that side (or at a
time fixed per episode) it switches to the far side and attacks there (a reference enemy of our own, not in the
paper). Spec: `--evader feinting`.

Frame: ENU, bearings from the PA centre counter-clockwise from east; SI units. Batched over worlds, deterministic
per episode: the two numbers it draws per episode (the feint side's offset and the latest switch time) come from
the episode's own constants (`policies.enemies.memory.unit_hash`), not from a generator.

- Feint side: the enemy's bearing from the PA when it first sees the episode, turned by up to SIDE_OFFSET_RAD to
  either side (drawn per episode).
- Threat: it flies the planning attacker (`policies.enemies.planning`) restricted to the entry points within
  THREAT_HALF_RAD of the feint side. If that side is open it goes in: a feint the pursuers ignore is an attack.
- Switch: once the side is covered (a pursuer could be at its entry point within COVER_S, by the bound of
  `policies.enemies.reach`) while the enemy is within THREAT_RANGE_M of the PA edge, or once the episode is older
  than its switch time (SWITCH_MIN_S + a draw x SWITCH_SPREAD_S), whichever comes first. For good: it does not feint
  twice.
- Strike: the planner restricted to the entry points at least STRIKE_OFF_RAD round from the feint side (the far
  half of the PA edge, which a ring that moved to cover the feint has left).
"""

from __future__ import annotations

import numpy as np

from policies.enemies.memory import EpisodeMemory, unit_hash
from policies.enemies.paths import entry_bearings_rad, entry_points_m
from policies.enemies.planning import PLAN_DEFAULT, fly_plan
from policies.enemies.reach import Pursuers
from sim.config import ScenarioConfig
from sim.frames import wrap_pi
from sim.world import World

SIDE_OFFSET_RAD = 0.8
THREAT_HALF_RAD = 0.45          # 3 of the planner's 16 entry points
STRIKE_OFF_RAD = np.pi / 2      # 7 of them
COVER_S = 3.0
THREAT_RANGE_M = 60.0
SWITCH_MIN_S = 40.0
SWITCH_SPREAD_S = 60.0

# per episode: the plan (planning.PLAN_DEFAULT), the feint side's bearing (rad), switched (0 / 1)
_DEFAULT = np.r_[PLAN_DEFAULT, 0.0, 0.0]


class FeintingAttacker:
    """The policy (`sim.policy` interface): `attacker(world, cfg) -> [B, A, 2]`, the enemy's row meaningful."""

    def __init__(self):
        self.memory = EpisodeMemory(_DEFAULT)
        self.__name__ = "feinting"

    def __call__(self, world: World, cfg: ScenarioConfig) -> np.ndarray:
        return self.decide(world, cfg)[0]

    def decide(self, world: World, cfg: ScenarioConfig) -> tuple[np.ndarray, dict]:
        """The actions [B, A, 2] and [B] arrays: `side_rad` (the feint side), `switched`, `entry_rad` (the entry
        point flown at)."""
        keys, state, fresh = self.memory.recall(world)
        e_rel = world.pos_m[:, -1] - world.pa_center_m
        offset_rad, switch_s = draws(keys)
        side = np.where(fresh, wrap_pi(np.arctan2(e_rel[:, 1], e_rel[:, 0]) + offset_rad), state[:, 3])
        switched = ~fresh & (state[:, 4] > 0)
        switched |= (world.step * cfg.dt_s >= switch_s) | covered(world, cfg, side)
        off = np.abs(wrap_pi(entry_bearings_rad()[None] - side[:, None]))              # [B, NE]
        entry_ok = np.where(switched[:, None], off >= STRIKE_OFF_RAD, off <= THREAT_HALF_RAD)
        actions, plan, choice = fly_plan(world, cfg, state[:, :3], fresh, entry_ok)
        given = state.copy()                     # what this step started from (a new episode: its side)
        given[:, 3] = side
        handed = np.concatenate([plan, side[:, None], switched[:, None]], axis=1)
        self.memory.store(keys, world.step, given, handed)
        return actions, {"side_rad": side, "switched": switched, "entry_rad": choice["entry_rad"]}


def draws(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per episode key [B]: the feint side's offset from the enemy's bearing (rad) and the latest switch time (s)."""
    offset_rad = SIDE_OFFSET_RAD * (2 * unit_hash(keys) - 1)
    return offset_rad, SWITCH_MIN_S + SWITCH_SPREAD_S * unit_hash(keys ^ np.uint64(0x5BD1E995))


def covered(world: World, cfg: ScenarioConfig, side_rad: np.ndarray) -> np.ndarray:
    """[B] True where a pursuer could be at the entry point on bearing `side_rad` [B] within COVER_S while the
    enemy is within THREAT_RANGE_M of the PA edge."""
    q = entry_points_m(world, side_rad[:, None])                                       # [B, 1, 2]
    soon = Pursuers.of(world, cfg, np.float64).arrival_s(q[..., 0], q[..., 1])[:, 0] <= COVER_S
    near = np.linalg.norm(world.pos_m[:, -1] - world.pa_center_m, axis=1) - world.pa_radius_m <= THREAT_RANGE_M
    return soon & near

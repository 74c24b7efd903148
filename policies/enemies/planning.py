"""The planning attacker: every step it re-plans two-leg approaches to the PA edge and flies the one with the most
time in hand over the pursuers (a reference enemy of our own, not in the paper). Spec: `--evader planning`.

Frame: ENU, headings counter-clockwise from east; SI units. Batched over worlds (numpy, no loop over worlds),
deterministic: no randomness at all.

Candidate paths (`policies.enemies.paths`), from the enemy's current state, always at its maximum speed:
- leg 1: turn toward heading h at the full heading rate, then straight, for tau seconds (h: 12 headings round the
  current one; tau: 0, 3, 6, 10, 15 s; tau = 0 has no leg 1);
- leg 2: straight from there to an entry point on the PA edge (16 bearings round the PA centre, fixed in the
  world; from each junction the 9 it can see). The turn onto leg 2 costs its angle / the heading rate;
- and the current plan carried on (its heading, tau less the time flown, its entry point).

Each path is scored by the pursuers' reach (`policies.enemies.reach`: for each point, the earliest time any alive
pursuer could be within capture range of it, from the pursuers' positions, headings, speeds, max speed and turn
rate) against the enemy's own arrival time t there:
- time advantage: the least, over the path, of (T(q) - t) / (t + 4 s) (`paths.TIME_OFFSET_S`), capped at
  ADVANTAGE_CAP. Positive: no pursuer can reach any point of the path before the enemy does. Relative to t so
  that from far away, where every absolute margin is hopeless, the plan still heads for the approach the pursuers
  cover worst;
- near-term margin: the least T(q) - t over the first 5 s (`paths.NEAR_S`); short of SLACK_S it costs NEAR_WEIGHT
  per second, so the enemy never flies into reach now for a gap that may open later (that can be re-planned, a
  capture cannot);
- hard constraint: every point stays 4 m (`paths.CLEARANCE_M`) beyond the collision distance of every NFZ and the
  battlefield edge (when nothing is clear, the least violating path);
- a small cost per second to the PA edge (TIME_COST_PER_S) breaks ties between safe paths.
score = min(advantage, ADVANTAGE_CAP) - TIME_COST_PER_S x arrival + NEAR_WEIGHT x min(near margin - SLACK_S, 0).
Hysteresis: the current plan is kept unless another scores HYSTERESIS more, so the enemy commits to an approach
early instead of dithering between two that score alike. The plan is the one piece of state: it is kept per
episode by `policies.enemies.memory` (the policy is handed worlds only). The enemy flies toward the plan with eq. 2
accelerations and heading rates within the scenario's limits (`sim.policy.steer`), through the enemy's safety
layer (`policies.safety`) as a last guard where a straight leg cuts a turn's corner.
"""

from __future__ import annotations

import numpy as np

from policies.enemies import paths as P
from policies.enemies.memory import EpisodeMemory
from policies.enemies.reach import Pursuers
from policies.safety import shield_evader
from sim.config import ScenarioConfig
from sim.frames import wrap_pi
from sim.policy import steer
from sim.world import World

ADVANTAGE_CAP = 1.0
SLACK_S = 1.5
NEAR_WEIGHT = 1.0                      # per second short of SLACK_S
TIME_COST_PER_S = 0.002
HYSTERESIS = 0.05
BLOCK_WORLDS = 32                      # worlds scored at a time (`choose`)

# the plan each episode carries: leg-1 heading (rad, ENU), leg-1 time left (s), entry index; no plan yet: entry -1
PLAN_DEFAULT = np.array([0.0, 0.0, -1.0])
entry_bearings_rad = P.entry_bearings_rad


class PlanningAttacker:
    """The policy (`sim.policy` interface): `attacker(world, cfg) -> [B, A, 2]`, the enemy's row meaningful."""

    def __init__(self):
        self.memory = EpisodeMemory(PLAN_DEFAULT)
        self.__name__ = "planning"

    def __call__(self, world: World, cfg: ScenarioConfig) -> np.ndarray:
        keys, plan, fresh = self.memory.recall(world)
        actions, handed, _ = fly_plan(world, cfg, plan, fresh)
        self.memory.store(keys, world.step, plan, handed)
        return actions


def fly_plan(world: World, cfg: ScenarioConfig, plan: np.ndarray, fresh: np.ndarray,
             entry_ok: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, dict]:
    """Re-plan from `plan` [B, 3] (PLAN_DEFAULT layout; ignored where `fresh`) and fly the chosen path one step.
    `entry_ok` [B, ENTRY_BEARINGS] restricts the entry points (None: all). Returns the actions [B, A, 2], the plan
    to hand on to the next step [B, 3], and the chosen path's figures (`choose`'s dict)."""
    choice = choose(world, cfg, plan, fresh, entry_ok)
    entry = P.entry_points_m(world, choice["entry_rad"])
    e = world.pos_m[:, -1]
    to_entry = np.arctan2(entry[:, 1] - e[:, 1], entry[:, 0] - e[:, 0])
    heading = np.zeros(world.heading_rad.shape)
    heading[:, -1] = np.where(choice["tau_s"] > 0, choice["heading_rad"], to_entry)
    speed = np.full(world.heading_rad.shape, cfg.evader_speed_max_m_s)
    actions = shield_evader(world, cfg, steer(world, cfg, heading, speed))
    handed = np.stack([choice["heading_rad"], np.maximum(choice["tau_s"] - cfg.dt_s, 0.0),
                       choice["entry"].astype(np.float64)], axis=1)
    return actions, handed, choice


def choose(world: World, cfg: ScenarioConfig, plan: np.ndarray, fresh: np.ndarray,
           entry_ok: np.ndarray | None = None) -> dict:
    """Score every candidate path (module docstring) and pick one per world. Returns [B] arrays: `heading_rad`
    and `tau_s` (leg 1; tau 0: straight at the entry point), `entry` (index) and `entry_rad` (its bearing),
    `score`, `advantage` (the time advantage), `near_margin_s`, `kept` (the current plan carried on).
    Scored BLOCK_WORLDS worlds at a time: each world's choice depends on that world alone, and the candidates'
    arrays of a block ([block, 50 x 9, U] float32) stay in the CPU's cache, where those of 256 worlds do not."""
    B = world.batch_size
    if B <= BLOCK_WORLDS:
        return _choose(world, cfg, plan, fresh, entry_ok)
    blocks = [slice(i, i + BLOCK_WORLDS) for i in range(0, B, BLOCK_WORLDS)]
    parts = [_choose(world.index(b), cfg, plan[b], np.asarray(fresh)[b],
                     None if entry_ok is None else np.asarray(entry_ok)[b]) for b in blocks]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _choose(world: World, cfg: ScenarioConfig, plan: np.ndarray, fresh: np.ndarray,
            entry_ok: np.ndarray | None) -> dict:
    """`choose` for one block of worlds."""
    B = world.batch_size
    reach = Pursuers.of(world, cfg)
    plan = np.asarray(plan, dtype=np.float64)
    has_plan = ~np.asarray(fresh, bool) & (plan[:, 2] >= 0)
    plan_h, plan_tau, plan_entry = plan[:, 0], np.where(has_plan, plan[:, 1], 0.0), plan[:, 2].astype(np.int64)
    jn = P.junctions(world, cfg, reach, plan_h, plan_tau)
    cand = P.paths(world, cfg, reach, jn, plan_entry, has_plan)
    J, K = jn.x.shape[1], P.VISIBLE

    score = (np.minimum(cand.advantage, P.F(ADVANTAGE_CAP)) - P.F(TIME_COST_PER_S) * cand.arrive_s
             + P.F(NEAR_WEIGHT) * np.minimum(cand.near_s - P.F(SLACK_S), 0.0))
    # last resorts, in order: a path that is not clear (the least violating), one through the PA to a farther entry
    # point (its figures are not the path's), one to an entry point that `entry_ok` rules out
    score = np.where(cand.clear_m > 0, score, P.F(-1e6) + np.maximum(cand.clear_m, P.F(-1e5)))
    score = np.where(cand.crosses, score - P.F(1e7), score)
    if entry_ok is not None:
        allowed = np.take_along_axis(np.asarray(entry_ok, bool), cand.entry, axis=1)
        score = np.where(allowed, score, score - P.F(1e8))
    score = score.reshape(B, J, K)
    # the plan carried on (its junction, its entry point: the middle one) scores HYSTERESIS more; without a plan its
    # junction is none
    score[:, -1, K // 2] += P.F(HYSTERESIS)
    score[:, -1] = np.where(has_plan[:, None], score[:, -1], -np.inf)
    flat = score.reshape(B, -1)
    rows = np.arange(B)
    best = np.argmax(flat, axis=1)
    j, m = best // K, cand.entry[rows, best]
    # the chosen junction as (heading, tau): none, the grid's (heading-major), the plan's
    D = len(P.LEG1_DURATIONS_S)
    g = np.clip(j - 1, 0, P.LEG1_HEADINGS * D - 1)
    grid = (j >= 1) & (j < J - 1)
    h0 = world.heading_rad[:, -1].astype(P.F).astype(np.float64)
    heading = np.where(grid, h0 + P.relative_headings_rad()[g // D], np.where(j == 0, 0.0, plan_h))
    tau = np.where(grid, np.asarray(P.LEG1_DURATIONS_S)[g % D],
                   np.where(j == 0, 0.0, np.where(plan_tau >= cfg.dt_s - 1e-9, plan_tau, 0.0)))
    return {"heading_rad": wrap_pi(heading), "tau_s": tau, "entry": m, "entry_rad": P.entry_bearings_rad()[m],
            "score": flat[rows, best], "advantage": cand.advantage[rows, best],
            "near_margin_s": cand.near_s[rows, best], "kept": (j == J - 1) & (best % K == K // 2)}

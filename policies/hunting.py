"""The scripted pursuit with a hunter: when the enemy stands off, the pursuer nearest it leaves the ring to chase
it (project choice, not in the paper). Spec: `--pursuers hunting` (or `policies.hunting:pursuers`); the base the
default pursuit policies correct (`policies/pretrained/residual_hunting_three_enemies_pursuer.pt`, the default,
and `residual_hunting_pursuer.pt`; `policies.residual`).

Why: the guard ring of `policies.scripted.pursuers` never leaves the PA, so an enemy that waits outside it is
never caught. The enemy trained through the safety layer (`policies/pretrained/cotrained_safe_evader.pt`) does
exactly that: the ring times out in 36-45% of the episodes at ratios 1.4-2
(docs/notebook/2026-12-12-enemy-trained-through-the-layer.md).

The rule (batched, no loop over worlds):
- Hunt when the episode is older than `WAIT_S`, at least `MIN_TEAM` pursuers are alive, and the enemy is more than
  `STAND_OFF_M` outside the PA edge; a team of at least `CLOSE_TEAM` up to speed ratio `CLOSE_MAX_RATIO` already
  hunts an enemy `CLOSE_STAND_OFF_M` out.
- The hunter: the alive pursuer nearest the enemy (one; two from five pursuers up gave the scripted enemy a gap
  it used: on seed 3000 at ratio 1.4 capture 95.3% with two, 98.7% with one, 96.7% for the ring alone). It flies
  a lead pursuit (the enemy's position advanced along its velocity by distance / closing speed) at full speed, with
  the scripted pursuit's NFZ and edge rules.
- The rest fly the scripted pursuit as a team without the hunter (guard posts for the smaller team).
- Otherwise the scripted pursuit, action for action. The rule is looked at every step: an enemy that comes back
  within the stand-off finds the hunter back at its post.

Why these distances: the hunter leaves a gap in the ring, and the scripted enemy, which circles just outside the
ring's reach and dashes through the first gap, uses it; the enemy that waits stays much farther out. With the ring
alone (seed 3000, 100 episodes, after 60 s) the scripted enemy stayed 56-79 m outside the PA edge at ratio 2 and
33-68 m at ratio 3 (10th-90th percentile), the waiting enemy 41-330 m (median 173 and 150 m). Sending the hunter at
60 m above ratio 1.5 raised breaches by the scripted enemy to 11-14% (capture 85-87% against 97-99.7% for the
ring); at ratio 1.4 the enemy is too slow to use the gap before it closes, except against a team of 3 (12.7%
breaches at 60 m). Set on seed 3000 (300 episodes per case; capture against the scripted enemy / the waiting one):
a 100 m stand-off gave 96.0 / 96.7% at ratio 2 (91% for 3 pursuers against the scripted enemy), 120 m 97.0 /
96.7%, 160 m 97.0 / 93.0% (81% for 6 pursuers against the waiting enemy); the ring alone 97.0 / 64.7%. At ratios 3
and 4, 120 m: 98.3 / 95.0% and 99.7 / 95.0% (ring 98.7 / 78.0% and 99.7 / 85.7%); at 1.4 (60 m from 4 pursuers,
120 m for 3): 98.7 / 98.7%. Held-out figures: docs/RESULTS.md, "A pursuit with a hunter".
"""

from __future__ import annotations

import numpy as np

from sim.config import ScenarioConfig
from sim.frames import velocity_enu
from sim.policy import steer
from sim.world import World
from policies import scripted
from policies.scripted import avoid_nfz, keep_clear_of_mates, keep_inside, lead_point, nfz_brake, unit

WAIT_S = 60.0             # episode time before anyone hunts (s)
STAND_OFF_M = 120.0       # the enemy is this far outside the PA edge (m) ...
CLOSE_STAND_OFF_M = 60.0  # ... or this far, for a team of at least CLOSE_TEAM up to speed ratio CLOSE_MAX_RATIO
CLOSE_TEAM = 4
CLOSE_MAX_RATIO = 1.5     # enemy / pursuer max speed
MIN_TEAM = 3              # alive pursuers needed to spare a hunter


def hunters(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """[B, U] True for the pursuer that hunts this step, if any (see the module docstring)."""
    U = world.n_pursuer_slots
    alive = world.alive[:, :U]
    n = alive.sum(axis=1)
    enemy = world.pos_m[:, -1]
    outside_m = np.linalg.norm(enemy - world.pa_center_m, axis=1) - world.pa_radius_m
    ratio = cfg.evader_speed_max_m_s / cfg.pursuer_speed_max_m_s
    close = (ratio <= CLOSE_MAX_RATIO) & (n >= CLOSE_TEAM)
    stand_off_m = np.where(close, CLOSE_STAND_OFF_M, STAND_OFF_M)
    hunting = ((world.step * cfg.dt_s > WAIT_S) & (outside_m > stand_off_m) & (n >= MIN_TEAM)
               & world.alive[:, -1])
    dist = np.where(alive, np.linalg.norm(world.pos_m[:, :U] - enemy[:, None], axis=-1), np.inf)
    rank = dist.argsort(axis=1, kind="stable").argsort(axis=1, kind="stable")
    return alive & (rank == 0) & hunting[:, None]


def pursuers(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """[B, A, 2]: the pursuer rows are meaningful; the last row is zero."""
    hunt = hunters(world, cfg)
    rows = np.flatnonzero(hunt.any(axis=1))
    if len(rows) == 0:
        return scripted.pursuers(world, cfg)
    U = world.n_pursuer_slots
    alive_rest = world.alive.copy()
    alive_rest[:, :U] &= ~hunt
    # the team without its hunter (every world's actions depend on that world alone, so the worlds with no
    # hunter get the scripted pursuit's own)
    actions = scripted.pursuers(world.replace(alive=alive_rest).read_only(), cfg)
    # the hunter: lead pursuit
    sub = world.index(rows)
    chase = lead_pursuit(sub, cfg)
    hunt_sub = hunt[rows]
    out = actions[rows]
    out[:, :U][hunt_sub] = chase[:, :U][hunt_sub]
    actions[rows] = out
    return actions


def lead_pursuit(world: World, cfg: ScenarioConfig, keep_clear: bool = False) -> np.ndarray:
    """[B, A, 2]: every pursuer row flies a lead pursuit of the enemy (its position advanced along its velocity by
    distance / closing speed) at full speed, with the scripted pursuit's NFZ and edge rules; the hunters' flight
    (here and in `policies.guard_ring`). `keep_clear`: also the scripted pursuit's push away from alive teammates
    (`scripted.keep_clear_of_mates`), for several hunters after one enemy."""
    U = world.n_pursuer_slots
    pos = world.pos_m[:, :U]
    enemy = world.pos_m[:, -1]
    dist = np.linalg.norm(enemy[:, None] - pos, axis=-1)
    lead = lead_point(enemy, velocity_enu(world.speed_m_s[:, -1], world.heading_rad[:, -1]), dist, cfg)
    return fly_to(world, cfg, lead, keep_clear)


def fly_to(world: World, cfg: ScenarioConfig, goal_m: np.ndarray, keep_clear: bool = False) -> np.ndarray:
    """[B, A, 2]: every pursuer row flies at full speed toward its goal [B, U, 2] (ENU, m), with the scripted
    pursuit's NFZ and edge rules, and with `keep_clear` the push away from alive teammates.
    The hunters' flight (the lead pursuit here, the squeeze of `policies.cornering`)."""
    U = world.n_pursuer_slots
    pos = world.pos_m[:, :U]
    desired = unit(goal_m - pos)
    if keep_clear:
        desired = keep_clear_of_mates(pos, world.alive[:, :U], desired)
    desired = keep_inside(cfg, pos, avoid_nfz(world, pos, desired))
    heading = np.zeros(world.heading_rad.shape)
    heading[:, :U] = np.arctan2(desired[..., 1], desired[..., 0])
    speed = np.zeros(world.heading_rad.shape)
    speed[:, :U] = np.where(nfz_brake(world, pos, world.heading_rad[:, :U]), cfg.pursuer_speed_min_m_s,
                            cfg.pursuer_speed_max_m_s)
    return steer(world, cfg, heading, speed)

"""The guarding pursuit: a full, even ring round the PA that nobody leaves, and hunters from the fourth pursuer on,
up to speed ratio GUARD_MAX_RATIO; above it the hunting pursuit (`policies.hunting`), since the ring does not hold a
faster enemy (project choice, not in the paper). Spec: `--pursuers guard` (or `policies.guard_ring:pursuers`).

Why: every other pursuit we have sends pursuers out of an arc of posts on the enemy's side to intercept it, and
leaves the far side of the PA open. The planning attacker (`policies.enemies.planning`) goes round to the gap: at
ratio 1.4 it breaches in 93% of the episodes against `hunting` (docs/RESULTS.md, the suite). A ring with its posts
2 pi / n apart all round the PA, each pursuer holding its post, leaves it no path it can fly before a pursuer is
there: on the tuning seed 3000 (100 episodes, ratio 1.4, 3-6 pursuers) the full ring alone was breached by no member
of the suite (the scripted ring: planning 94% breaches), but caught the planning attacker in none of the episodes
either (it waits outside, to the time limit).

The rule (batched, no loop over worlds, no state):
- the ring: the first `RING_TEAM` alive pursuers by slot, on the posts of `sim.guard.guard_posts(full_ring=True)`
  (PA radius + half the enemy's distance outside it / speed ratio, 3-25 m outside the edge, one post on the
  enemy's bearing), flown by the scripted pursuit's post-keeping with nobody sent to intercept; a ring pursuer
  chases only an enemy within `CLOSE_M`;
- the hunters: every alive pursuer after those, from the start, flying a lead pursuit (`policies.hunting`) that
  keeps clear of its teammates (`scripted.keep_clear_of_mates`). Chosen by slot, not by distance: with "the nearest
  to the enemy" the sets swapped as the enemy moved and the ring was never formed (seed 3000, ratio 1.4, planning:
  capture 19%, breach 60%; by slot 15% and 4%). Without keeping clear, two hunters after one enemy collided: 1.08
  pursuers lost an episode (60 episodes; 0.07 keeping clear).
- a ring pursuer chases only an enemy within CLOSE_M: at 20 m the planning attacker drew it out and breached in 84%
  of the episodes (0-15 m: 4%; seed 3000, before the hunters kept clear).

Tuning (seed 3000, 100 episodes, ratio 1.4; the rule as shipped): the planning attacker captured in 15% of the
episodes and breaching in none; the feinting one 32% / 1%; the scripted enemy 95% / 0% (`hunting`: 98%). A ring of 4 caught
the planning attacker in 6%, a ring of 2 in 15% with 74% breaches (hunters by distance). At ratio 2 the ring does
not hold: the planning attacker breached it in 99% of the episodes with or without hunters (the full ring of every
pursuer 91%, 5-16 m outside the edge 90-99%), the scripted enemy in 87% (`hunting` captures it in 96-99% at every
ratio held out). Above GUARD_MAX_RATIO the rule is therefore the hunting pursuit's, action for action
(`ring_and_hunters` is the rule itself at any ratio). Held-out figures: docs/RESULTS.md.
"""

from __future__ import annotations

import numpy as np

from sim.config import ScenarioConfig
from sim.world import World
from policies import hunting, scripted
from policies.hunting import lead_pursuit

GUARD_MAX_RATIO = 1.5   # enemy / pursuer max speed up to which the ring flies (tuned at 1.4 and 2 only)
RING_TEAM = 3        # alive pursuers that hold the ring; the rest hunt
CLOSE_M = 12.0       # a ring pursuer chases an enemy this close (m), else it holds its post


def hunters(world: World) -> np.ndarray:
    """[B, U] True for the pursuers that hunt: the alive ones after the first RING_TEAM alive by slot."""
    alive = world.alive[:, :world.n_pursuer_slots]
    return alive & (np.cumsum(alive, axis=1) > RING_TEAM)


def pursuers(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """[B, A, 2]: the pursuer rows are meaningful; the last row is zero. The ring and hunters up to
    GUARD_MAX_RATIO, the hunting pursuit above it."""
    if cfg.evader_speed_max_m_s / cfg.pursuer_speed_max_m_s > GUARD_MAX_RATIO:
        return hunting.pursuers(world, cfg)
    return ring_and_hunters(world, cfg)


def ring_and_hunters(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """[B, A, 2]: the ring and the hunters (module docstring), at any ratio."""
    U = world.n_pursuer_slots
    hunt = hunters(world)
    ring_alive = world.alive.copy()
    ring_alive[:, :U] &= ~hunt
    # the ring plans without the hunters (each world's actions depend on that world alone)
    actions = scripted.pursuers(world.replace(alive=ring_alive).read_only(), cfg, full_ring=True,
                                engage_s_x_ratio=0.0, close_m=CLOSE_M)
    rows = np.flatnonzero(hunt.any(axis=1))
    if len(rows):
        chase = lead_pursuit(world.index(rows), cfg, keep_clear=True)
        out = actions[rows]
        out[:, :U] = np.where(hunt[rows][..., None], chase[:, :U], out[:, :U])
        actions[rows] = out
    return actions

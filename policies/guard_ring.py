"""The guarding pursuit: one pursuer holds the post on the enemy's bearing from the PA, nobody else guards, and
the rest hunt, up to speed ratio GUARD_MAX_RATIO; above it the hunting pursuit (`policies.hunting`), since the post
does not hold a faster enemy (project choice, not in the paper). Spec: `--pursuers guard` (or
`policies.guard_ring:pursuers`).

Why: every other pursuit we have sends pursuers out of an arc of posts on the enemy's side to intercept it, and a
pursuer that leaves its post opens the PA. The planning attacker (`policies.enemies.planning`) flies through the
opening: at ratio 1.4 it breaches in 91.5% of the held-out episodes against `hunting` (docs/RESULTS.md, the suite).
A pursuer that never leaves the post on the enemy's line in, and turns with it round the PA, leaves it no path it
can fly before that pursuer is there, and frees every other pursuer to hunt.

The rule (batched, no loop over worlds, no state):
- the ring: the first RING_TEAM alive pursuers by slot on the posts of `sim.guard.guard_posts(full_ring=True)`
  (PA radius + half the enemy's distance outside it / speed ratio, 3-25 m outside the edge, one post on the
  enemy's bearing; more than one post 2 pi / n apart all round the PA), flown by the scripted pursuit's
  post-keeping with nobody sent to intercept; a ring pursuer chases only an enemy within CLOSE_M;
- the hunters: every other alive pursuer, from the start, flying a lead pursuit (`policies.hunting`) that keeps
  clear of its teammates (`scripted.keep_clear_of_mates`).

Tuning (seed 3000, 100 episodes per case, ratio 1.4, 3-6 pursuers; capture / breach against scripted, planning,
feinting, cotrained_evader+safety, cotrained_safe_evader):
- RING_TEAM 1 (shipped): 97/0, 26/2, 49/1, 100/0, 99/0%;
- RING_TEAM 2: 89/0, 19/0, 47/0, 100/0, 99/0%; RING_TEAM 3: 95/0, 15/0, 32/1, 100/0, 94/0%;
- nobody on a post (everyone hunts): planning 21/78%, feinting 44/55%: the post is what holds the PA;
- every pursuer on a full ring, nobody hunting: no breach by any member, and the planning attacker never caught
  (it waits outside to the time limit); the capped arc of `scripted` instead: planning 4/94%.
- Hunters by slot, not "the nearest to the enemy": with the nearest the sets swapped as the enemy moved and the
  ring never formed (RING_TEAM 3, planning: 19/60%; by slot 15/4%). Without keeping clear, two hunters after one
  enemy collided: 1.08 pursuers lost an episode (60 episodes; 0.07 keeping clear).
- CLOSE_M: at 20 m the planning attacker drew a ring pursuer out and breached in 84% of the episodes (0-15 m: 4%;
  RING_TEAM 3, before the hunters kept clear).
- Ratio 2: the post does not hold. Planning breached in 90% (RING_TEAM 1), 92% (2) and 99% (3, and the full ring of
  every pursuer 91%); the scripted enemy in 52 / 65 / 87%, where `hunting` captures it in 96-99% at every ratio
  held out. Above GUARD_MAX_RATIO the rule is therefore the hunting pursuit's, action for action
  (`ring_and_hunters` is the rule itself at any ratio).
Held-out figures: docs/RESULTS.md, the reference enemy suite.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from sim.config import ScenarioConfig
from sim.world import World
from policies import hunting, scripted

GUARD_MAX_RATIO = 1.5   # enemy / pursuer max speed up to which the post is held (tuned at 1.4 and 2 only)
RING_TEAM = 1           # alive pursuers on the ring's posts; the rest hunt
CLOSE_M = 12.0          # a ring pursuer chases an enemy this close (m), else it holds its post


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


def ring_and_hunters(world: World, cfg: ScenarioConfig, hunt: Callable | None = None) -> np.ndarray:
    """[B, A, 2]: the ring and the hunters (module docstring), at any ratio. `hunt(world, cfg) -> [B, A, 2]` flies
    the hunters (default: the lead pursuit keeping clear of teammates; `policies.cornering` squeezes instead)."""
    U = world.n_pursuer_slots
    hunting_now = hunters(world)
    ring_alive = world.alive.copy()
    ring_alive[:, :U] &= ~hunting_now
    # the ring plans without the hunters (each world's actions depend on that world alone)
    actions = scripted.pursuers(world.replace(alive=ring_alive).read_only(), cfg, full_ring=True,
                                engage_s_x_ratio=0.0, close_m=CLOSE_M)
    chase = hunting.lead_pursuit(world, cfg, keep_clear=True) if hunt is None else hunt(world, cfg)
    actions[:, :U] = np.where(hunting_now[..., None], chase[:, :U], actions[:, :U])
    return actions

"""The cornering pursuit: the guarding pursuit's post on the enemy's line in, and hunters that squeeze the enemy's
Voronoi cell instead of chasing it (project choice, not in the paper). Spec: `--pursuers corner` (or
`policies.cornering:pursuers`); also a residual base (`policies.residual.BASES`).

Why: against the guarding pursuit (`policies.guard_ring`) the planning attacker no longer gets in at ratio 1.4, but
it is caught in about one episode in five: it waits outside, and hunters that all lead-chase a faster enemy trail
it round the battlefield to the time limit (docs/notebook/2026-12-25-the-guarding-pursuit.md). A faster enemy is
caught where it has no room: against the battlefield's edge or in a corner, boxed in by several pursuers. So each
hunter flies to shrink the region the enemy is closer to than to any pursuer (its Voronoi cell in the battlefield,
as in the area-minimising pursuit of Huang et al., "Guaranteed decentralized pursuit-evasion in the plane with
multiple pursuers", CDC 2011): toward the middle of the edge its own cell shares with the enemy's. The team then
closes in from the sides it holds and pins the enemy against an edge or an NFZ, where the hunter that comes within
CLOSE_M of it takes the lead pursuit for the capture.

The rule (batched, no loop over worlds, no state), up to speed ratio CORNER_MAX_RATIO (above it the hunting
pursuit, action for action):
- the post: the guarding pursuit's (`guard_ring.ring_and_hunters`, the first alive pursuer by slot);
- the enemy's cell: cast RAYS rays from the enemy's position advanced LEAD_S seconds along its velocity (kept
  inside the battlefield); along each ray the cell ends at the nearest bisector with an alive pursuer (the post
  included) or at the battlefield's edge. NFZs are not in the cell (the enemy cannot cross them either);
- a hunter that owns rays (shares an edge with the enemy's cell) heads for CELL_WEIGHT x the middle of its edge
  (the boundary points of its rays, weighted by their length) + (1 - CELL_WEIGHT) x the lead point of
  `policies.hunting`; a hunter that owns none, or is within CLOSE_M of the enemy, flies the lead pursuit;
- at full speed, keeping clear of teammates, with the scripted pursuit's NFZ and edge rules.

Tuning (seed 3000, 100-200 episodes per case, ratio 1.4, 3-6 pursuers; capture % against scripted / planning /
feinting; the guarding pursuit on the same episodes 97 / 24-26 / 49):
- the plain cell (CELL_WEIGHT 1, LEAD_S 0): 70 / 59 / 79; the enemy's cell from its position 4 s ahead: 65 / 74 /
  78; 8 s: 75 / 54 / 69; 15 s: 76 / 25 / 33;
- the scripted enemy's misses are timeouts 20-130 m from the PA edge, far from the battlefield's edge: it circles
  the PA and the cell's edges move faster than the hunters. Mixing in the lead point helps: CELL_WEIGHT 0.5: 86 /
  58 / 68; 0.75 (kept; 200 episodes): 79.5 / 70.5 / 86.0; 0.85 (seed 3001): 74 / 69 / 86 (0.75 there: 78 / 63 /
  75);
- lead pursuit within CLOSE_M 12 / 25 (kept) / 40 / 80 / 120 m (CELL_WEIGHT 1): planning 58 / 59 / 56 / 37 / 40%;
  only the nearest hunter on the lead pursuit: 87 / 48 / 67;
- the cell of a faster enemy (the Apollonius circles of speed ratio 1.4 instead of bisectors; 200 episodes): 86.0
  / 49.5 / 64.0;
- nobody on the post (every pursuer squeezes): 85.5 / 72.5 / 76.5 with 11-28% breaches: the post still holds the PA.
- the last minute on the lead pursuit (200 episodes): 86.5 / 69.5 / 82.0; from 200 s / 150 s
  on: 88.0 / 63.5 / 78.5 and 88.0 / 51.5 / 71.5. The scripted enemy presses for the PA late
  (`policies.scripted.evader`), and the lead pursuit catches it then. Not kept: the worst case over the suite is
  the headline, and with the last minute it fell, by 1 point here and by 3 held out (docs/notebook/
  2026-12-25-the-cornering-pursuit.md; the rule is commit c569600);
- ratio 2 (100 episodes): 93 / 16 / 25 with 84% breaches by the planning attacker; the hunting pursuit on the same
  episodes: 96 / 3 / 3 with 96-97% breaches. Ratios 3 and 4: 0-2% against the attackers with 98-100% breaches, and
  the scripted enemy 60% and 11%: the post does not hold and the squeeze opens the PA, hence CORNER_MAX_RATIO.
Held-out figures: docs/RESULTS.md, the reference enemy suite.
"""

from __future__ import annotations

import math

import numpy as np

from sim.config import ScenarioConfig
from sim.frames import velocity_enu
from sim.guard import guard_posts
from sim.world import World
from policies import guard_ring, hunting
from policies.scripted import lead_point

CORNER_MAX_RATIO = 2.5   # enemy / pursuer max speed up to which the hunters squeeze (tuned at 1.4, 2, 3 and 4)
RAYS = 72                # rays cast from the enemy to find its cell
LEAD_S = 4.0             # the cell is the enemy's position this far ahead along its velocity (s)
CELL_WEIGHT = 0.75       # a hunter's goal: this share of its edge's middle, the rest the lead point
CLOSE_M = 25.0           # a hunter this close to the enemy flies the lead pursuit (m)

# ENU unit rays, counter-clockwise from east; math.cos / math.sin so that every CPU gets the same constants
_RAY_ANGLES_RAD = [2.0 * math.pi * k / RAYS for k in range(RAYS)]
RAY_X = np.array([math.cos(a) for a in _RAY_ANGLES_RAD])
RAY_Y = np.array([math.sin(a) for a in _RAY_ANGLES_RAD])


def pursuers(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """[B, A, 2]: the pursuer rows are meaningful; the last row is zero. The post and the squeezing hunters up to
    CORNER_MAX_RATIO, the hunting pursuit above it."""
    if cfg.evader_speed_max_m_s / cfg.pursuer_speed_max_m_s > CORNER_MAX_RATIO:
        return hunting.pursuers(world, cfg)
    return guard_ring.ring_and_hunters(world, cfg, hunt=squeeze)


def enemy_cell_edges(world: World, cfg: ScenarioConfig, centre_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The Voronoi cell in the battlefield of the point `centre_m` [B, 2] (ENU, m) among the alive pursuers, by RAYS
    rays. Returns the middle of each pursuer's edge with the cell [B, U, 2] (its rays' boundary points weighted by
    their length; meaningless where it has none) and which pursuers share an edge [B, U] bool."""
    U = world.n_pursuer_slots
    cx, cy = centre_m[:, 0:1], centre_m[:, 1:2]                                       # [B, 1]
    # the battlefield's edge along each ray [B, K]
    with np.errstate(divide="ignore"):
        to_x = np.where(RAY_X > 0, (cfg.width_m - cx) / RAY_X, np.where(RAY_X < 0, -cx / RAY_X, np.inf))
        to_y = np.where(RAY_Y > 0, (cfg.height_m - cy) / RAY_Y, np.where(RAY_Y < 0, -cy / RAY_Y, np.inf))
    edge = np.minimum(to_x, to_y)
    # the bisector with pursuer i along ray k: |d|^2 / (2 d.u), where d = pursuer - centre and d.u > 0
    dx = world.pos_m[:, :U, 0] - cx                                                   # [B, U]
    dy = world.pos_m[:, :U, 1] - cy
    along = dx[..., None] * RAY_X + dy[..., None] * RAY_Y                             # [B, U, K]
    sq = (dx * dx + dy * dy)[..., None]
    with np.errstate(divide="ignore", invalid="ignore"):
        bisector = np.where((along > 1e-9) & world.alive[:, :U, None], sq / (2.0 * along), np.inf)
    nearest = bisector.min(axis=1)                                                    # [B, K]
    owner = np.where(nearest < edge, bisector.argmin(axis=1), -1)
    reach = np.minimum(nearest, edge)
    px, py = cx + reach * RAY_X, cy + reach * RAY_Y                                   # boundary points [B, K]
    weight = (owner[:, None, :] == np.arange(U)[None, :, None]) * reach[:, None, :]   # [B, U, K]
    total = weight.sum(axis=2)
    safe = np.maximum(total, 1e-9)
    middle = np.stack([(weight * px[:, None]).sum(axis=2) / safe, (weight * py[:, None]).sum(axis=2) / safe], -1)
    return middle, total > 0


def squeeze(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """[B, A, 2]: every pursuer row flies the squeeze of the module docstring (the hunters' flight)."""
    return hunting.fly_to(world, cfg, squeeze_goals(world, cfg), keep_clear=True)


def squeeze_goals(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """[B, U, 2] ENU (m): the point each pursuer row heads for in the squeeze (its cell edge's middle blended with
    the lead point, or the lead point)."""
    U = world.n_pursuer_slots
    pos = world.pos_m[:, :U]
    enemy = world.pos_m[:, -1]
    enemy_vel = velocity_enu(world.speed_m_s[:, -1], world.heading_rad[:, -1])
    ahead = np.clip(enemy + LEAD_S * enemy_vel, 1.0, np.array([cfg.width_m, cfg.height_m]) - 1.0)
    middle, shares = enemy_cell_edges(world, cfg, ahead)
    dist = np.linalg.norm(enemy[:, None] - pos, axis=-1)
    lead = lead_point(enemy, enemy_vel, dist, cfg)
    cell = shares & (dist >= CLOSE_M)
    return np.where(cell[..., None], CELL_WEIGHT * middle + (1.0 - CELL_WEIGHT) * lead, lead)


def corner_goals(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """[B, U, 2] ENU (m): where the cornering pursuit sends each pursuer, at any ratio: the guard (the first alive
    pursuer by slot) to its post on the enemy's line in (`sim.guard.guard_posts` of a ring of one), the hunters to
    their squeeze goal. (The guard's flight also intercepts near the PA, `policies.scripted`; this is its post.)"""
    U = world.n_pursuer_slots
    hunting_now = guard_ring.hunters(world)
    ring_alive = world.alive.copy()
    ring_alive[:, :U] &= ~hunting_now
    post = guard_posts(world.replace(alive=ring_alive).read_only(), cfg, full_ring=True)
    return np.where(hunting_now[..., None], squeeze_goals(world, cfg), post)

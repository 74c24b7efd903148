"""Guard posts: the team's formation plan around the PA (project choice, not in the paper).

Posts sit on a circle around the PA, PA radius + (enemy distance - PA radius) x `RING_FRAC` / speed ratio,
clipped to `RING_MIN_M`..`RING_MAX_M` outside the PA edge, `POST_SPACING_PER_RATIO_RAD` x speed ratio apart (at
most `POST_SPACING_MAX_RAD`, and at most 2 pi / n: a full even ring), centred on the enemy's bearing from the PA.
One post always sits on that bearing, the enemy's straight line in: an odd team's middle post, and an even team is
shifted half a spacing counter-clockwise to put one there (a symmetric even team leaves its widest-open gap on
exactly that line). Posts are matched to alive pursuers by the cyclic rotation of their angular order around the
PA with the least squared angle error, so neighbours never cross. The plan needs every teammate's position (shared
over comms) and the enemy's.

Why a spacing and not an arc: with posts spread over a fixed arc the gap between neighbours grew as the team
shrank, and the scripted pursuit's capture rate swung with the team size (at ratio 4: 2% / 3% / 50% / 40% with
3 / 4 / 5 / 6 pursuers). The spacing was chosen on seed 3000 (60-120 episodes per team size and ratio; the
reported figures use the held-out seeds 1000+, docs/RESULTS.md).

Why the spacing is capped at 0.6 rad (it was 1.05): a fast enemy that attacks early (the co-trained one) went
between two posts 1.05 rad apart (33 m of arc on a ring 3 m outside the PA edge, less two 10 m capture discs): at
ratio 4 it breached in 14.7% of the episodes on seed 3000, with the cap at 0.6 rad in 2.0% (0.5: 1.0%, 0.8:
8.7%), while the capture rate against the scripted enemy did not drop (96.5% -> 97.5% over ratios 1.4-4). The
denser arc leaves more of the circle open behind the team; the scripted enemy, which seeks the widest gap, did not
turn that into breaches in those runs.

Used by the scripted pursuit (`policies.scripted.pursuers`) and, as a hint, by the observation (`sim.observe`,
fields `post_dist` / `post_bearing`), so a learned policy and the scripted one plan from the same formation.
"""

from __future__ import annotations

import functools

import numpy as np

from sim.config import ScenarioConfig
from sim.derived import derived
from sim.geometry import wrap_pi_fast
from sim.world import World

RING_FRAC = 0.5
RING_MIN_M = 3.0
RING_MAX_M = 25.0
POST_SPACING_PER_RATIO_RAD = 0.37
POST_SPACING_MAX_RAD = 0.6


def guard_posts(world: World, cfg: ScenarioConfig, full_ring: bool = False) -> np.ndarray:
    """[B, U, 2] ENU guard post of each pursuer slot (m); dead or absent slots get a post too (ignore it).
    `full_ring`: the posts 2 pi / n apart, an even ring all round the PA (still turned to put one post on the
    enemy's bearing), instead of the capped spacing; the guarding pursuit's (`policies.guard_ring`)."""
    U = world.n_pursuer_slots
    B = world.batch_size
    alive = world.alive[:, :U]
    ratio = cfg.evader_speed_max_m_s / cfg.pursuer_speed_max_m_s
    pa = world.pa_center_m
    pa_r = world.pa_radius_m[:, None]
    rel = world.pos_m - pa[:, None]                                                  # [B, A, 2] from the PA
    rel_x, rel_y = rel[..., 0], rel[..., 1]
    polar = np.arctan2(rel_y, rel_x)                                                 # [B, A] bearings
    D = np.hypot(rel_x[:, -1:], rel_y[:, -1:])                                       # [B, 1]
    phi_e = polar[:, -1:]                                                            # [B, 1]

    n = np.add.reduce(alive, 1, keepdims=True)                                       # [B, 1]
    # pa_r + clip(out, RING_MIN_M, RING_MAX_M): the same number as clipping pa_r + out to pa_r + the bounds, since
    # rounding pa_r + x is monotone in x
    ring = np.minimum(np.maximum((D - pa_r) * (RING_FRAC / ratio), RING_MIN_M), RING_MAX_M)
    ring += pa_r
    # match pursuers to posts: cyclic rotations of the angular order around the PA, least squared angle error
    bearing = wrap_pi_fast(polar[:, :U] - phi_e)                                     # [B, U]
    rank = np.where(alive, bearing, np.inf).argsort(axis=1, kind="stable").argsort(axis=1, kind="stable")
    posts, penalty = _post_tables(cfg, U, full_ring)
    cand = rank + n * (U * U)
    ang = posts.reshape(-1)[cand[None] + _rotation_starts(U)]                        # [S, B, U] post angle
    error = wrap_pi_fast(bearing[None] - ang)
    error *= error
    cost = np.add.reduce(np.where(alive[None], error, 0.0), 2)                       # [S, B]
    cost += penalty.take(n[:, 0], axis=1)                                            # only n rotations
    my_ang = ang[cost.argmin(axis=0), _arange(B)] + phi_e                        # [B, U]
    out = np.empty((B, U, 2))                                                        # pa + ring (cos, sin)
    np.cos(my_ang, out=out[..., 0])
    np.sin(my_ang, out=out[..., 1])
    out *= ring[..., None]
    out += pa[:, None]
    return out


def _post_tables(cfg: ScenarioConfig, U: int, full_ring: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Per team size n = 0..U (0 planned as 1), read-only, in sim.derived (keyed by U, and (U, True) for a full ring):
    [U + 1, S, U] the post angle (relative to the enemy's bearing from the PA) of the pursuer of angular rank r
    under rotation s, post_rel[(r + s) % n]; [S, U + 1] the cost penalty of rotation s, inf for s >= n."""
    cache = derived(cfg).guard_post_tables
    key = (U, True) if full_ring else U
    if key not in cache:
        ratio = cfg.evader_speed_max_m_s / cfg.pursuer_speed_max_m_s
        n = np.maximum(np.arange(U + 1), 1)[:, None]                                 # [U + 1, 1]
        nf = n.astype(float)
        k = np.arange(U)
        capped = np.inf if full_ring else min(POST_SPACING_PER_RATIO_RAD * ratio, POST_SPACING_MAX_RAD)
        spacing = np.minimum(capped, 2 * np.pi / nf)
        # post angles relative to the enemy's bearing, in angular order (less than one turn): centred, and an even team
        # shifted half a spacing so that one post is at 0 (entries k >= n are never read)
        post_rel = spacing * (k - (nf - 1) / 2) + np.where(n % 2 == 0, spacing / 2, 0.0)   # [U + 1, U]
        index = (k[None, None, :] + k[None, :, None]) % n[:, :, None]                # [U + 1, S, U]
        posts = np.take_along_axis(post_rel, index.reshape(U + 1, -1), axis=1).reshape(U + 1, U, U)
        penalty = np.where(k[:, None] < n[None, :, 0], 0.0, np.inf)                  # [S, U + 1]
        posts.flags.writeable = penalty.flags.writeable = False
        cache[key] = posts, penalty
    return cache[key]


@functools.lru_cache(maxsize=64)
def _rotation_starts(U: int) -> np.ndarray:
    """[U, 1, 1] int64 s * U: the offset of rotation s in a team size's [S, U] block of the post table (read-only)."""
    starts = (np.arange(U) * U)[:, None, None]
    starts.flags.writeable = False
    return starts


@functools.lru_cache(maxsize=64)
def _arange(n: int) -> np.ndarray:
    """np.arange(n), read-only (cached)."""
    a = np.arange(n)
    a.flags.writeable = False
    return a

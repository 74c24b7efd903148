"""Guard posts (`sim.guard`): spacing, one post on the enemy's line for every team size, matching by angular order."""

import math

import numpy as np
import pytest

from sim import guard
from sim.config import ScenarioConfig
from sim.world import build_world

PA = np.array([250.0, 250.0])


def _posts(n_pursuers: int, ratio: float, enemy_bearing_rad: float = 0.0, enemy_dist_m: float = 200.0,
           full_ring: bool = False):
    cfg = ScenarioConfig(n_nfz=0, speed_ratio=ratio)
    # pursuers on a 60 m circle round the PA, spread round the enemy's side in angular order
    angles = enemy_bearing_rad + np.linspace(-1.0, 1.0, n_pursuers)
    pursuers = PA + 60.0 * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    enemy = PA + enemy_dist_m * np.array([math.cos(enemy_bearing_rad), math.sin(enemy_bearing_rad)])
    world = build_world(cfg, pursuers, 2.0, 0.0, enemy, 2.0, math.pi, PA)
    posts = guard.guard_posts(world, cfg, full_ring)[0, :n_pursuers]
    rel = posts - PA
    bearing = np.arctan2(rel[:, 1], rel[:, 0]) - enemy_bearing_rad
    return cfg, np.hypot(rel[:, 0], rel[:, 1]), (bearing + np.pi) % (2 * np.pi) - np.pi


@pytest.mark.parametrize("n_pursuers", [1, 2, 3, 4, 5, 6])
@pytest.mark.parametrize("ratio", [1.4, 2.0, 4.0])
def test_one_post_on_the_enemy_line_and_even_spacing(n_pursuers, ratio):
    cfg, radius, bearing = _posts(n_pursuers, ratio, enemy_bearing_rad=0.7)
    spacing = min(guard.POST_SPACING_PER_RATIO_RAD * ratio, guard.POST_SPACING_MAX_RAD, 2 * math.pi / n_pursuers)
    assert np.min(np.abs(bearing)) == pytest.approx(0.0, abs=1e-9)     # a post on the enemy's straight line in
    if n_pursuers > 1:
        # matched in angular order: the pursuers were placed counter-clockwise, so the posts are too
        assert np.allclose(np.diff(np.unwrap(bearing)), spacing)
    # ring: PA radius + (enemy distance - PA radius) x RING_FRAC / ratio, clipped to 3..25 m outside the edge
    expected = cfg.pa_radius_m + min(max((200.0 - cfg.pa_radius_m) * guard.RING_FRAC / ratio, guard.RING_MIN_M),
                                     guard.RING_MAX_M)
    assert np.allclose(radius, expected)


def test_even_team_is_shifted_half_a_spacing_counter_clockwise():
    _, _, bearing = _posts(4, 1.4)
    spacing = guard.POST_SPACING_PER_RATIO_RAD * 1.4
    assert spacing < guard.POST_SPACING_MAX_RAD                  # the ratio sets the spacing here, not the cap
    assert np.allclose(bearing, spacing * np.array([-1.0, 0.0, 1.0, 2.0]))


def test_full_ring_when_the_spacing_would_overlap():
    cfg = ScenarioConfig(speed_ratio=4.0)
    # at ratio 4 the spacing is the cap, 0.6 rad: 10 posts span 5.4 rad, 11 would need 6.6 rad > 2 pi, so 11 form an
    # even ring (no team of 3-6 gets there; a config with more pursuer slots does)
    assert guard.POST_SPACING_MAX_RAD * 10 < 2 * math.pi < guard.POST_SPACING_MAX_RAD * 11
    posts, _ = guard._post_tables(cfg, 11)                  # [team size, rotation, rank]
    assert np.allclose(np.diff(np.sort(posts[10, 0, :10])), guard.POST_SPACING_MAX_RAD)
    eleven = np.sort(posts[11, 0])
    assert np.allclose(np.diff(eleven), 2 * math.pi / 11) and eleven[-1] - eleven[0] < 2 * math.pi


def _gaps(bearing: np.ndarray) -> np.ndarray:
    """The angles between neighbouring posts all round the PA (rad), summing to 2 pi."""
    b = np.sort(bearing % (2 * math.pi))
    return np.append(np.diff(b), 2 * math.pi - (b[-1] - b[0]))


@pytest.mark.parametrize("n_pursuers", [2, 3, 4, 5, 6])
@pytest.mark.parametrize("ratio", [1.4, 4.0])
def test_full_ring_is_even_all_round_with_a_post_on_the_enemy_line(n_pursuers, ratio):
    # the guarding pursuit's ring (policies.guard_ring): 2 pi / n apart whatever the ratio, on the same radius
    cfg, radius, bearing = _posts(n_pursuers, ratio, enemy_bearing_rad=-2.0, full_ring=True)
    _, capped_radius, capped = _posts(n_pursuers, ratio, enemy_bearing_rad=-2.0)
    assert np.min(np.abs(bearing)) == pytest.approx(0.0, abs=1e-9)
    assert np.allclose(_gaps(bearing), 2 * math.pi / n_pursuers)
    assert np.allclose(radius, capped_radius)
    # the capped arc leaves a wider gap behind the team, and its table is a different one
    assert _gaps(capped).max() > 2 * math.pi / n_pursuers + 0.1
    assert guard._post_tables(cfg, 6) is not guard._post_tables(cfg, 6, full_ring=True)

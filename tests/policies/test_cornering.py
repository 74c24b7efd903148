"""The cornering pursuit (`policies.cornering`): the enemy's Voronoi cell by rays (checked by hand), where the
hunters fly, and that it catches the planning attacker where the guarding pursuit lets it wait (same episodes)."""

import math

import numpy as np
import pytest

from policies import cornering, guard_ring, hunting
from policies.enemies.planning import PlanningAttacker
from policies.loader import load_policy
from policies.residual import base_pursuit
from policies.scripted import lead_point
from sim.config import ScenarioConfig
from sim.evaluate import episode_worlds, run_episodes
from sim.frames import velocity_enu
from sim.world import Outcome, build_world

CENTRE = np.array([250.0, 250.0])


def _world(pursuers_m, alive=None, enemy_m=CENTRE, enemy_heading_rad=0.0, pursuer_heading_rad=0.0):
    cfg = ScenarioConfig(n_nfz=0, speed_ratio=1.4)          # 500 m x 500 m
    pursuers_m = np.asarray(pursuers_m, dtype=float)
    world = build_world(cfg, pursuers_m, 2.0, pursuer_heading_rad, np.asarray(enemy_m, float), 3.5, enemy_heading_rad,
                        np.array([100.0, 100.0]), pursuer_alive=alive)
    return cfg, world


def _shares(shares, n):
    """The first n slots' flags; the padding slots (no pursuer) never share an edge."""
    assert not shares[0, n:].any()
    return shares[0, :n].tolist()


def test_one_pursuer_east_shares_the_bisector_and_its_middle_is_level_with_the_enemy():
    # the enemy at the centre, one pursuer 100 m east: the cell's east side is the bisector x = 300 from the bottom
    # edge to the top (the rays within 78.7 deg of east reach it before the edges); by symmetry its middle is
    # (300, 250)
    cfg, world = _world([[350.0, 250.0], [0.0, 0.0], [0.0, 0.0]], alive=[True, False, False])
    middle, shares = cornering.enemy_cell_edges(world, cfg, world.pos_m[:, -1])
    assert _shares(shares, 3) == [True, False, False]
    assert middle[0, 0] == pytest.approx([300.0, 250.0], abs=1e-9)


def test_a_pursuer_behind_another_shares_no_edge():
    # 100 m and 200 m east on the same line: the nearer one's bisector (x = 300) hides the farther one's (x = 350);
    # the one 80 m north shares the edge y = 290, cut at x = 300 by the east bisector: its middle lies west of the enemy
    cfg, world = _world([[350.0, 250.0], [450.0, 250.0], [250.0, 330.0]])
    middle, shares = cornering.enemy_cell_edges(world, cfg, world.pos_m[:, -1])
    assert _shares(shares, 3) == [True, False, True]
    assert middle[0, 2, 1] == pytest.approx(290.0)
    assert middle[0, 2, 0] < 250.0                     # the edge y = 290 runs from the west edge to x = 300


def test_the_battlefield_edge_closes_the_cell():
    # the enemy 20 m from the east edge, one pursuer 100 m west of it: its bisector is x = 430, and the rays
    # between it and the east edge belong to no pursuer
    cfg, world = _world([[380.0, 250.0]], enemy_m=[480.0, 250.0])
    middle, shares = cornering.enemy_cell_edges(world, cfg, world.pos_m[:, -1])
    assert _shares(shares, 1) == [True]
    assert middle[0, 0, 0] == pytest.approx(430.0)


def test_a_hunter_heads_for_its_edge_mixed_with_the_lead_point_and_a_close_one_leads():
    # the far hunter heads 120 deg (ENU), between its goal (112 deg) and the lead point (150 deg), so that the two
    # ask for different turns within the rate limit
    cfg, world = _world([[350.0, 250.0], [262.0, 250.0]], enemy_heading_rad=math.pi / 2,
                        pursuer_heading_rad=math.radians(120.0))
    enemy = world.pos_m[:, -1]
    vel = velocity_enu(world.speed_m_s[:, -1], world.heading_rad[:, -1])
    ahead = enemy + cornering.LEAD_S * vel
    middle, _ = cornering.enemy_cell_edges(world, cfg, ahead)
    dist = np.linalg.norm(enemy[:, None] - world.pos_m[:, :world.n_pursuer_slots], axis=-1)
    lead = lead_point(enemy, vel, dist, cfg)
    goal = lead.copy()
    goal[0, 0] = cornering.CELL_WEIGHT * middle[0, 0] + (1 - cornering.CELL_WEIGHT) * lead[0, 0]   # far: the cell
    assert dist[0, 1] < cornering.CLOSE_M                                                          # close: leads
    assert np.array_equal(cornering.squeeze(world, cfg), hunting.fly_to(world, cfg, goal, keep_clear=True))
    assert not np.array_equal(cornering.squeeze(world, cfg), hunting.fly_to(world, cfg, lead, keep_clear=True))


def test_the_post_is_the_guarding_pursuits_and_above_the_corner_ratio_it_is_the_hunting_pursuit():
    cfg = ScenarioConfig(speed_ratio=1.4)
    world = episode_worlds(cfg, 3000, 0, 6)
    actions = cornering.pursuers(world, cfg)
    guard = guard_ring.ring_and_hunters(world, cfg)
    first = np.argmax(world.alive[:, :world.n_pursuer_slots], axis=1)
    rows = np.arange(world.batch_size)
    assert np.array_equal(actions[rows, first], guard[rows, first])          # the post
    assert not np.array_equal(actions, guard)                                # the hunters differ
    fast = ScenarioConfig(speed_ratio=3.0)
    world = episode_worlds(fast, 3000, 0, 6)
    assert 3.0 > cornering.CORNER_MAX_RATIO
    assert np.array_equal(cornering.pursuers(world, fast), hunting.pursuers(world, fast))


def test_loaded_by_name_as_a_pursuit_and_as_a_residual_base():
    cfg = ScenarioConfig()
    assert load_policy("corner", cfg, "pursuers") is cornering.pursuers
    assert base_pursuit("corner") is cornering.pursuers
    with pytest.raises(ValueError, match="pursuit"):
        load_policy("corner", cfg, "evader")


def test_catches_the_planning_attacker_where_the_guarding_pursuit_lets_it_wait():
    # tuning seed 3000, episodes 8-15 at ratio 1.4 (3-6 pursuers, 6 NFZs): the guarding pursuit times out in 4 of
    # them (the attacker waits outside, the hunters trail it), the cornering pursuit captures all 8
    cfg = ScenarioConfig(speed_ratio=1.4)
    corner = run_episodes(cfg, cornering.pursuers, PlanningAttacker(), 8, 3000, batch_size=8, first=8)["outcome"]
    guard = run_episodes(cfg, guard_ring.pursuers, PlanningAttacker(), 8, 3000, batch_size=8, first=8)["outcome"]
    assert np.sum(corner == Outcome.CAPTURED) >= 7
    assert np.sum(corner == Outcome.CAPTURED) >= np.sum(guard == Outcome.CAPTURED) + 3
    assert not np.any(corner == Outcome.BREACHED)


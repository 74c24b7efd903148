"""The guarding pursuit (`policies.guard_ring`): who holds the post (or a ring of them) and who hunts, where they
fly, and that it keeps the planning attacker out where the hunting pursuit lets it in (same episodes)."""

import math

import numpy as np
import pytest

from policies import guard_ring, hunting, scripted
from policies.enemies.planning import PlanningAttacker
from policies.loader import load_policy
from sim.config import ScenarioConfig
from sim.evaluate import episode_worlds, run_episodes
from sim.guard import guard_posts
from sim.world import Outcome, build_world

PA = np.array([250.0, 250.0])


def _world(n_pursuers: int, alive=None):
    cfg = ScenarioConfig(n_nfz=0, speed_ratio=1.4)
    angles = np.linspace(0.0, 2.0, n_pursuers)
    pursuers = PA + 60.0 * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    world = build_world(cfg, pursuers, 2.0, 0.0, PA + np.array([-200.0, 0.0]), 3.0, 0.0, PA)
    if alive is not None:
        a = world.alive.copy()
        a[0, :len(alive)] = alive
        world = world.replace(alive=a)
    return cfg, world


@pytest.mark.parametrize("ring_team, n_pursuers, hunters", [(1, 3, [1, 2]), (1, 6, [1, 2, 3, 4, 5]), (3, 3, []),
                                                          (3, 4, [3]), (3, 6, [3, 4, 5])])
def test_the_first_alive_by_slot_hold_the_ring_the_rest_hunt(ring_team, n_pursuers, hunters, monkeypatch):
    monkeypatch.setattr(guard_ring, "RING_TEAM", ring_team)
    _, world = _world(n_pursuers)
    assert np.flatnonzero(guard_ring.hunters(world)[0]).tolist() == hunters


def test_a_lost_ring_pursuer_is_replaced_by_the_next_by_slot(monkeypatch):
    _, world = _world(6, alive=[False, True, True, True, True, True])
    assert np.flatnonzero(guard_ring.hunters(world)[0]).tolist() == [2, 3, 4, 5]       # slot 1 holds the post
    monkeypatch.setattr(guard_ring, "RING_TEAM", 3)
    _, world = _world(6, alive=[True, False, True, True, True, True])
    assert np.flatnonzero(guard_ring.hunters(world)[0]).tolist() == [4, 5]             # 0, 2 and 3 hold the ring


def _ring_alone(world, cfg, ring_team: int):
    """The world with only the first `ring_team` pursuers alive, and the scripted pursuit's actions there with the
    guarding pursuit's settings: what the ring flies."""
    ring_alive = world.alive.copy()
    ring_alive[0, ring_team:world.n_pursuer_slots] = False
    ring_world = world.replace(alive=ring_alive)
    return ring_world, scripted.pursuers(ring_world.read_only(), cfg, full_ring=True, engage_s_x_ratio=0.0,
                                         close_m=guard_ring.CLOSE_M)


def test_the_post_is_on_the_enemy_line_and_the_hunters_fly_the_lead_pursuit():
    cfg, world = _world(5)
    actions = guard_ring.ring_and_hunters(world.read_only(), cfg)
    chase = hunting.lead_pursuit(world, cfg, keep_clear=True)
    assert np.array_equal(actions[0, 1:5], chase[0, 1:5])
    ring_world, ring = _ring_alone(world, cfg, 1)
    assert np.array_equal(actions[0, :1], ring[0, :1])
    post = guard_posts(ring_world, cfg, full_ring=True)[0, 0] - PA
    assert math.atan2(post[1], post[0]) == pytest.approx(math.pi)            # the enemy is due west of the PA
    assert np.all(actions[0, -1] == 0.0)


def test_a_ring_of_three_heads_for_posts_all_round_the_pa(monkeypatch):
    monkeypatch.setattr(guard_ring, "RING_TEAM", 3)
    cfg, world = _world(5)
    actions = guard_ring.ring_and_hunters(world.read_only(), cfg)
    ring_world, ring = _ring_alone(world, cfg, 3)
    assert np.array_equal(actions[0, :3], ring[0, :3])
    # the three posts are 2 pi / 3 apart (the capped arc would be 0.52 rad apart at this ratio)
    posts = guard_posts(ring_world, cfg, full_ring=True)[0, :3] - PA
    bearings = np.sort(np.arctan2(posts[:, 1], posts[:, 0]))
    assert np.allclose(np.diff(bearings), 2 * math.pi / 3)


def test_loaded_by_name_as_a_pursuit_only():
    cfg = ScenarioConfig()
    assert load_policy("guard", cfg, "pursuers") is guard_ring.pursuers
    with pytest.raises(ValueError, match="pursuit"):
        load_policy("guard", cfg, "evader")


def test_keeps_the_planning_attacker_out_where_the_hunting_pursuit_lets_it_in():
    # tuning seed 3000, episodes 0-7 at ratio 1.4 (3-6 pursuers, 6 NFZs): the planning attacker breaches against
    # `hunting` in most of them and against the guarding pursuit in none
    cfg = ScenarioConfig(speed_ratio=1.4)
    guard = run_episodes(cfg, guard_ring.pursuers, PlanningAttacker(), 8, 3000, batch_size=8)["outcome"]
    hunt = run_episodes(cfg, hunting.pursuers, PlanningAttacker(), 8, 3000, batch_size=8)["outcome"]
    assert not np.any(guard == Outcome.BREACHED)
    assert np.sum(hunt == Outcome.BREACHED) >= 5
    assert np.sum(guard == Outcome.CAPTURED) >= np.sum(hunt == Outcome.CAPTURED)
    assert set(np.unique(guard)) <= {Outcome.CAPTURED, Outcome.TIMEOUT, Outcome.EVADER_LOST}


def test_above_the_guard_ratio_it_is_the_hunting_pursuit():
    cfg = ScenarioConfig(speed_ratio=2.0)
    world = episode_worlds(cfg, 3000, 0, 6)
    assert 2.0 > guard_ring.GUARD_MAX_RATIO
    assert np.array_equal(guard_ring.pursuers(world, cfg), hunting.pursuers(world, cfg))
    assert not np.array_equal(guard_ring.ring_and_hunters(world, cfg), hunting.pursuers(world, cfg))


def test_hunters_keep_clear_of_each_other():
    # two hunters side by side 6 m apart, the enemy far ahead: keeping clear turns them apart, the plain lead pursuit
    # flies them on parallel (the hunting pursuit's single hunter keeps it)
    cfg = ScenarioConfig(n_nfz=0, speed_ratio=1.4)
    pursuers = PA + np.array([[0.0, 0.0], [0.0, 6.0]])
    world = build_world(cfg, pursuers, 2.5, 0.0, PA + np.array([150.0, 3.0]), 3.0, math.pi, PA - 100.0)
    plain = hunting.lead_pursuit(world, cfg)[0, :2, 1]
    clear = hunting.lead_pursuit(world, cfg, keep_clear=True)[0, :2, 1]
    assert clear[0] < plain[0] and clear[1] > plain[1]          # the lower one turns clockwise, the upper one not

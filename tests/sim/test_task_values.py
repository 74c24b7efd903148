"""Observation and reward values on a hand-built world, computed by hand."""

import math

import numpy as np
import pytest

from sim.config import ScenarioConfig
from sim.observe import OBS_FIELDS, PAPER_OBS_DIM, observe
from sim.step import step
from sim.world import build_world

CFG = ScenarioConfig(n_nfz=0)


def _world():
    # Pursuer at (200, 250) facing east at 2 m/s; the enemy 90 m east of it facing west at 2 m/s; PA at (100, 250).
    return build_world(CFG, [[200.0, 250.0]], 2.0, 0.0, [290.0, 250.0], 2.0, math.pi, [100.0, 250.0])


def test_observation_by_hand():
    obs = observe(_world(), CFG)[0]
    diag = math.hypot(500, 500)
    pursuer = dict(zip(OBS_FIELDS, obs[0]))
    # One pursuer: its slot is on the enemy's line to the PA, 8 m west of the enemy: (282, 250).
    assert pursuer["x"] == pytest.approx(0.4) and pursuer["y"] == pytest.approx(0.5)
    assert pursuer["speed"] == pytest.approx(2.0 / 2.5)
    assert pursuer["heading"] == pytest.approx(0.0)
    assert pursuer["goal_dist"] == pytest.approx(82.0 / diag)
    assert pursuer["goal_bearing"] == pytest.approx(0.0, abs=1e-6)
    assert pursuer["track0_dist"] == pytest.approx(0.9)  # the enemy 90 m ahead, radar range 100 m
    assert pursuer["track0_bearing"] == pytest.approx(0.0, abs=1e-6)
    assert np.all(obs[0, 8:PAPER_OBS_DIM] == 0)  # no more tracks: zero padding
    # version 2 extras: the PA 100 m behind, the enemy 90 m ahead flying at it, the guard post between them
    assert pursuer["pa_dist"] == pytest.approx(100.0 / diag)
    assert abs(pursuer["pa_bearing"]) == pytest.approx(1.0)
    assert pursuer["target_dist"] == pytest.approx(90.0 / diag)
    assert pursuer["target_bearing"] == pytest.approx(0.0, abs=1e-6)
    assert abs(pursuer["target_course"]) == pytest.approx(1.0)
    assert pursuer["target_speed"] == pytest.approx(2.0 / 2.5)
    # one pursuer, ratio 1.4: ring 30 + (190 - 30) * 0.5 / 1.4 = 87 m clipped to 30 + 25 = 55 m, on the enemy's
    # bearing from the PA: (155, 250), 45 m behind the pursuer
    assert pursuer["post_dist"] == pytest.approx(45.0 / diag)
    assert abs(pursuer["post_bearing"]) == pytest.approx(1.0)

    enemy = dict(zip(OBS_FIELDS, obs[-1]))
    assert enemy["speed"] == pytest.approx(2.0 / 3.5)
    assert abs(enemy["heading"]) == pytest.approx(1.0)  # pi (wrapped to -pi)
    assert enemy["goal_dist"] == pytest.approx(190.0 / diag)
    assert enemy["goal_bearing"] == pytest.approx(0.0, abs=1e-6)
    assert enemy["track0_dist"] == pytest.approx(0.9)
    assert enemy["pa_dist"] == pytest.approx(190.0 / diag)
    assert enemy["pa_bearing"] == pytest.approx(0.0, abs=1e-6)
    assert enemy["target_dist"] == pytest.approx(90.0 / diag)  # its nearest pursuer
    assert enemy["target_bearing"] == pytest.approx(0.0, abs=1e-6)
    assert abs(enemy["target_course"]) == pytest.approx(1.0)
    assert enemy["target_speed"] == pytest.approx(2.0 / 3.5)
    assert enemy["post_dist"] == 0 and enemy["post_bearing"] == 0
    assert pursuer["nfz_dist"] == 1 and pursuer["nfz_bearing"] == 0   # no NFZ: (1, 0)
    assert np.all(obs[1:-1] == 0)  # absent slots observe zeros


def test_nearest_nfz_by_hand():
    cfg = ScenarioConfig(n_nfz=2)
    # Pursuer at (200, 250) facing east; NFZs of radius 20 centred 50 m north (edge 30 m) and 90 m west (edge 70 m)
    w = build_world(cfg, [[200.0, 250.0]], 2.0, 0.0, [290.0, 250.0], 2.0, math.pi, [100.0, 100.0],
                    nfz_center_m=[[200.0, 300.0], [110.0, 250.0]], nfz_radius_m=[20.0, 20.0])
    pursuer = dict(zip(OBS_FIELDS, observe(w, cfg)[0, 0]))
    assert pursuer["nfz_dist"] == pytest.approx(30.0 / cfg.radar_range_m)
    assert pursuer["nfz_bearing"] == pytest.approx(-0.5)     # heading 0 minus bearing +pi/2, over pi
    enemy = dict(zip(OBS_FIELDS, observe(w, cfg)[0, -1]))
    assert enemy["nfz_dist"] == pytest.approx((math.hypot(90.0, 50.0) - 20.0) / cfg.radar_range_m)
    far = build_world(cfg, [[200.0, 250.0]], 2.0, 0.0, [450.0, 450.0], 2.0, math.pi, [100.0, 100.0],
                      nfz_center_m=[[200.0, 300.0]], nfz_radius_m=[20.0])
    assert observe(far, cfg)[0, -1, OBS_FIELDS.index("nfz_dist")] == 1.0   # beyond radar range: clipped


def test_rewards_by_hand():
    world = _world()
    after, res = step(world, np.zeros((1, world.n_agents, 2)), CFG)
    # Both move 1 m toward each other: d_tar 90 -> 88; the enemy 190 -> 189 m from the PA.
    r_all = CFG.b_all_per_m * 2.0
    r_single = CFG.b_target_per_m * abs(88.0 - CFG.encircle_radius_m)  # no comms neighbours
    assert res.rewards[0, 0] == pytest.approx(CFG.c_all * r_all + CFG.c_single * r_single)
    assert res.rewards[0, -1] == pytest.approx(CFG.evader_b_all * CFG.b_all_per_m * 1.0)
    assert np.all(res.rewards[0, 1:-1] == 0)


def test_evader_step_cost_is_taken_from_the_enemy_only():
    world = _world()
    cfg = CFG.replace(evader_step_cost=1.5)
    _, plain = step(world, np.zeros((1, world.n_agents, 2)), CFG)
    _, costly = step(world, np.zeros((1, world.n_agents, 2)), cfg)
    assert costly.rewards[0, -1] == pytest.approx(plain.rewards[0, -1] - 1.5)
    np.testing.assert_array_equal(costly.rewards[0, :-1], plain.rewards[0, :-1])


def test_evader_lost_reward_when_the_enemy_crashes():
    # the enemy 1 m from the battlefield's east edge, flying east: out of bounds after the step
    cfg = CFG.replace(evader_lost_reward=-200.0)
    w = build_world(cfg, [[200.0, 250.0]], 2.0, 0.0, [cfg.width_m - 0.5, 250.0], 2.0, 0.0, [100.0, 250.0])
    _, plain = step(w, np.zeros((1, w.n_agents, 2)), CFG)
    _, lost = step(w, np.zeros((1, w.n_agents, 2)), cfg)
    assert plain.events.lost[0, -1]
    assert lost.rewards[0, -1] == pytest.approx(plain.rewards[0, -1] - 200.0)
    np.testing.assert_array_equal(lost.rewards[0, :-1], plain.rewards[0, :-1])


def test_danger_reward_between_teammates():
    cfg = CFG
    w = build_world(cfg, [[200.0, 250.0], [200.0, 255.0]], 1.0, 0.0, [450.0, 450.0], 2.0, 0.0, [100.0, 100.0])
    _, res = step(w, np.zeros((1, w.n_agents, 2)), cfg)
    # 5 m apart after the step (both move east): inside d_safe 8 m -> b_danger * (8 - 5) each
    w_no = build_world(cfg, [[200.0, 250.0], [200.0, 300.0]], 1.0, 0.0, [450.0, 450.0], 2.0, 0.0, [100.0, 100.0])
    _, res_no = step(w_no, np.zeros((1, w_no.n_agents, 2)), cfg)
    danger = cfg.c_danger * cfg.b_danger_per_m * (cfg.safe_dist_m - 5.0)
    # The formation and progress terms differ between the two worlds; isolate danger via the config weight.
    cfg0 = cfg.replace(c_danger=0.0)
    _, res0 = step(w, np.zeros((1, w.n_agents, 2)), cfg0)
    np.testing.assert_allclose(res.rewards[0, :2] - res0.rewards[0, :2], [danger, danger])
    assert res_no.rewards[0, 0] == pytest.approx(step(w_no, np.zeros((1, 7, 2)), cfg0)[1].rewards[0, 0])

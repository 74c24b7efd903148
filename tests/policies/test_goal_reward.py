"""The goal reward of the batched env (`sim.env`, `goal_reward_per_m`): potential-based shaping toward each
pursuer's goal point, checked by hand against the distances, through resets, and as a run's config key."""

import numpy as np
import pytest

from policies import cornering
from policies.gm_td3 import GMTD3Config
from policies.goals import goal_function
from policies.ppo import PPOConfig
from sim.config import ScenarioConfig
from sim.encircle import rendezvous_points
from sim.env import BatchedPursuitEnv

CFG = ScenarioConfig()


def _pair(weight, goal="corner", cfg=CFG, n=6, seed=4):
    fn = goal_function(goal)
    plain = BatchedPursuitEnv(cfg, n, seed=seed, pursuer_goals=fn)
    paid = BatchedPursuitEnv(cfg, n, seed=seed, pursuer_goals=fn, goal_reward_per_m=weight)
    assert np.array_equal(plain.reset(), paid.reset())
    return plain, paid


def _goal_dist(world, goal):
    fn = goal_function(goal)
    points = rendezvous_points(world, CFG) if fn is None else fn(world, CFG)
    return np.linalg.norm(points - world.pos_m[:, :world.n_pursuer_slots], axis=-1)


@pytest.mark.parametrize("goal", ["corner", "ring"])
def test_each_step_pays_the_metres_closed_on_the_goal_of_each_state(goal):
    plain, paid = _pair(0.3, goal)
    U = CFG.n_pursuer_slots
    for _ in range(20):
        d_before = _goal_dist(paid.world, goal)
        actions = cornering.pursuers(paid.world, CFG)
        obs0, r0, *_ = plain.step(actions)
        obs1, r1, _, _, info = paid.step(actions)
        assert np.array_equal(obs0, obs1)                    # the worlds and observations are the same
        d_after = _goal_dist(paid.world, goal)
        acting = info["acting"][:, :U]
        expected = np.where(acting, 0.3 * (d_before - d_after), 0.0)
        np.testing.assert_allclose(r1[:, :U] - r0[:, :U], expected, rtol=0, atol=1e-9)
        assert np.array_equal(r1[:, U], r0[:, U])            # the enemy is not paid
        assert np.abs(expected).max() > 0.1                  # the pursuers do move relative to their goals


def test_it_telescopes_over_an_episode_and_restarts_on_reset():
    cfg = CFG.replace(time_limit_s=6.0)                          # 12 steps, then every world resets
    plain, paid = _pair(0.5, cfg=cfg, n=4)
    U = cfg.n_pursuer_slots
    start = _goal_dist(paid.world, "corner")
    shaping = np.zeros((4, U))
    for t in range(30):
        actions = cornering.pursuers(paid.world, cfg)
        _, r0, _, _, info0 = plain.step(actions)
        _, r1, _, _, info = paid.step(actions)
        shaping += r1[:, :U] - r0[:, :U]
        if info["done"].any():
            done = info["done"]
            end = _goal_dist(info["final_world"], "corner")
            whole = info["final_world"].alive[:, :U] & done[:, None]          # alive from start to end
            assert whole.any()
            np.testing.assert_allclose(shaping[whole], 0.5 * (start - end)[whole], atol=1e-9)
            np.testing.assert_allclose(info["episode_return"][done, :U] - info0["episode_return"][done, :U],
                                       shaping[done], atol=1e-9)
            shaping[done] = 0.0
            start = np.where(info["done"][:, None], _goal_dist(paid.world, "corner"), start)
    assert t == 29


def test_zero_weight_changes_nothing_and_a_bad_weight_is_refused():
    plain, paid = _pair(0.0)
    actions = cornering.pursuers(paid.world, CFG)
    assert np.array_equal(plain.step(actions)[1], paid.step(actions)[1])
    for bad in (float("nan"), float("inf")):
        with pytest.raises(ValueError, match="goal_reward_per_m"):
            BatchedPursuitEnv(CFG, 2, goal_reward_per_m=bad)


def test_the_learners_take_it_as_a_config_key():
    assert PPOConfig().goal_reward_per_m == 0.0 and GMTD3Config().fast.goal_reward_per_m == 0.0
    assert PPOConfig.from_dict({"goal_reward_per_m": 0.25}).goal_reward_per_m == 0.25
    assert GMTD3Config.from_dict({"fast": {"goal_reward_per_m": 0.25}}).fast.goal_reward_per_m == 0.25

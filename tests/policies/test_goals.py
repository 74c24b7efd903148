"""What the goal fields point at (`policies.goals`): the observation, the checkpoint's spec, the policy wrapper and
the batched env all agree; the paper's slots stay the default, byte for byte."""

import math

import numpy as np
import pytest
import torch

from policies import checkpoint as ckpt
from policies import cornering
from policies.goals import goal_function, observe_with_goals
from policies.networks import Actor
from sim.config import ScenarioConfig
from sim.encircle import rendezvous_points
from sim.env import BatchedPursuitEnv
from sim.observe import OBS_DIM, SLICE, observation_spec, observe
from sim.scenario import sample_worlds

CFG = ScenarioConfig()
GOAL = slice(SLICE["goal_dist"], SLICE["goal_bearing"] + 1)


def _worlds(n=4, seed=0):
    return sample_worlds(CFG, np.random.default_rng(seed), n).read_only()


def test_ring_is_the_paper_observation_and_corner_changes_only_the_goal_fields():
    world = _worlds()
    plain = observe(world, CFG)
    assert np.array_equal(observe_with_goals(world, CFG, "ring"), plain)
    assert np.array_equal(observe(world, CFG, goal_m=rendezvous_points(world, CFG)), plain)
    corner = observe_with_goals(world, CFG, "corner")
    other = np.ones(OBS_DIM, bool)
    other[GOAL] = False
    assert np.array_equal(corner[..., other], plain[..., other])
    assert np.array_equal(corner[:, -1], plain[:, -1])                  # the enemy's goal is the PA either way
    # by hand for one alive pursuer: distance / diagonal and (heading - bearing) / pi to its cornering goal
    goal_m = cornering.corner_goals(world, CFG)
    b, i = 0, int(np.flatnonzero(world.alive[0, :-1])[1])
    d = goal_m[b, i] - world.pos_m[b, i]
    bearing = math.atan2(d[1], d[0])
    turn = (world.heading_rad[b, i] - bearing + math.pi) % (2 * math.pi) - math.pi
    assert corner[b, i, SLICE["goal_dist"]] == pytest.approx(math.hypot(*d) / CFG.diagonal_m, rel=1e-5)
    assert corner[b, i, SLICE["goal_bearing"]] == pytest.approx(turn / math.pi, abs=1e-5)
    assert not np.allclose(corner[..., GOAL], plain[..., GOAL])


def test_corner_goals_send_the_guard_to_its_post_and_the_hunters_to_the_squeeze():
    world = _worlds()
    goal_m = cornering.corner_goals(world, CFG)
    squeeze = cornering.squeeze_goals(world, CFG)
    for b in range(world.batch_size):
        alive = np.flatnonzero(world.alive[b, :-1])
        guard, hunters = alive[0], alive[1:]
        assert np.array_equal(goal_m[b, hunters], squeeze[b, hunters])
        assert not np.allclose(goal_m[b, guard], squeeze[b, guard])


def test_the_checkpoint_records_the_goal_and_the_policy_observes_with_it(tmp_path):
    actor = Actor(OBS_DIM, 2, torch.Generator().manual_seed(0))
    ring = ckpt.save(tmp_path / "ring.pt", ckpt.actor_payload(actor, "pursuer", CFG))
    corner = ckpt.save(tmp_path / "corner.pt", ckpt.actor_payload(actor, "pursuer", CFG, obs_goal="corner"))
    assert "goal" not in ckpt.load(ring)["obs_spec"]                  # the specs stored before the key still match
    assert ckpt.load(corner)["obs_spec"] == observation_spec(CFG, "corner")
    p_ring, p_corner = ckpt.load_actor_policy(ring, CFG), ckpt.load_actor_policy(corner, CFG)
    assert (p_ring.obs_goal, p_corner.obs_goal) == ("ring", "corner")
    world = _worlds()
    scale = np.array([CFG.accel_max_m_s2, CFG.heading_rate_max_rad_s])
    for policy, goal in ((p_ring, "ring"), (p_corner, "corner")):
        expect = actor(torch.from_numpy(observe_with_goals(world, CFG, goal))).detach().numpy() * scale
        assert np.allclose(policy(world, CFG), expect, atol=1e-6)
    assert not np.allclose(p_ring(world, CFG)[:, :-1], p_corner(world, CFG)[:, :-1])


def test_unknown_goals_are_refused_with_the_choices():
    with pytest.raises(ValueError, match="obs_goal 'voronoi'.*corner.*ring"):
        goal_function("voronoi")
    actor = Actor(OBS_DIM, 2, torch.Generator().manual_seed(0))
    with pytest.raises(ValueError, match="for pursuer actors"):
        ckpt.ActorPolicy(actor, "evader", obs_goal="corner")


def test_a_stored_unknown_goal_is_a_checkpoint_error(tmp_path):
    actor = Actor(OBS_DIM, 2, torch.Generator().manual_seed(0))
    payload = ckpt.actor_payload(actor, "pursuer", CFG)
    payload["obs_spec"] = {**payload["obs_spec"], "goal": "voronoi"}
    path = ckpt.save(tmp_path / "odd.pt", payload)
    with pytest.raises(ckpt.CheckpointError, match="obs_goal 'voronoi'"):
        ckpt.load_actor_policy(path, CFG)


def test_the_batched_env_observes_with_its_goals_through_resets():
    env = BatchedPursuitEnv(CFG.replace(time_limit_s=5.0), 3, seed=0, pursuer_goals=goal_function("corner"))
    obs = env.reset()
    assert np.array_equal(obs, observe_with_goals(env.world, env.cfg, "corner"))
    actions = np.zeros((3, env.n_agents, 2))
    for _ in range(12):                                                # past the 5 s limit: every world resets
        obs, _, _, _, info = env.step(actions)
        assert np.array_equal(obs, observe_with_goals(env.world, env.cfg, "corner"))
    assert env.world.step.max() < 10

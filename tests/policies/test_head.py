"""The policy head: one function from an actor's tanh output to the action flown, for evaluation and training."""

import numpy as np
import pytest
import torch

from policies import checkpoint as ckpt
from policies import scripted
from policies.head import action_scale, actor_action
from policies.networks import Actor, flat_to_actor_
from policies.rollout import fly
from policies.train import Trainer
from sim.config import ScenarioConfig
from sim.env import BatchedPursuitEnv
from sim.evaluate import episode_worlds
from sim.observe import ACTION_DIM, OBS_DIM
from tests.policies.test_train import tiny

SCALE = np.array([4.0, 0.5])


def test_a_bare_tanh_output_is_scaled_to_the_limits():
    out = np.array([[1.0, -1.0], [0.25, 0.5]], np.float32)
    head = actor_action(out, SCALE)
    assert head.tanh.dtype == np.float32 and np.array_equal(head.tanh, out)
    assert head.action.dtype == np.float64
    assert np.array_equal(head.action, [[4.0, -0.5], [1.0, 0.25]])
    assert np.array_equal(action_scale(ScenarioConfig()), [ScenarioConfig().accel_max_m_s2,
                                                           ScenarioConfig().heading_rate_max_rad_s])


def test_noise_is_added_before_the_clip_in_the_output_dtype():
    out = np.array([[0.9, -0.9], [0.0, 0.0]], np.float32)
    before = out.copy()
    head = actor_action(out, SCALE, noise=np.array([[0.5, -0.5], [0.125, -0.25]], np.float32))
    assert head.tanh.dtype == np.float32
    assert np.array_equal(head.tanh, [[1.0, -1.0], [0.125, -0.25]])
    assert np.array_equal(head.action, [[4.0, -0.5], [0.5, -0.125]])
    assert np.array_equal(out, before)                              # the input is not written


def test_a_residual_corrects_its_base_and_is_clipped_and_records_the_correction():
    base = np.array([[2.0, 0.25], [-4.0, 0.0]])                    # physical units: 0.5, 0.5 and -1, 0 of the limits
    zero = actor_action(np.zeros((2, 2), np.float32), SCALE, base=base, residual_scale=0.5)
    assert np.array_equal(zero.action, base)                         # a zero actor flies its base
    assert np.array_equal(zero.tanh, np.zeros((2, 2)))              # ...and records no correction
    full = actor_action(np.ones((2, 2), np.float32), SCALE, base=base, residual_scale=0.5)
    assert np.array_equal(full.action / SCALE, [[1.0, 1.0], [-0.5, 0.5]])   # clip(base / limits + 0.5 x 1)
    assert np.array_equal(full.tanh, np.ones((2, 2)))
    # rows: only the masked rows correct their base (given for those rows only); the others fly the actor's action
    some = actor_action(np.ones((2, 2), np.float32), SCALE, base=base[1:], residual_scale=0.5,
                        rows=np.array([False, True]))
    assert np.array_equal(some.action, [[4.0, 0.5], [-2.0, 0.25]])


def test_the_shield_replaces_the_action_and_with_record_the_replay_keeps_what_flew():
    out = np.array([[0.5, 0.5], [0.5, -0.5]], np.float32)
    turn_left = lambda a: np.column_stack([a[:, 0], np.full(len(a), 0.3)])
    plain = actor_action(out, SCALE, shield=turn_left)
    assert np.array_equal(plain.action, [[2.0, 0.3], [2.0, 0.3]])
    assert np.array_equal(plain.tanh, out)                          # eval: the actor's own output
    kept = actor_action(out, SCALE, shield=turn_left, record=True, rows=np.array([False, True]))
    assert kept.tanh.dtype == np.float32
    assert np.array_equal(kept.tanh, [[0.5, 0.5], [0.5, np.float32(0.3 / 0.5)]])
    assert np.array_equal(kept.action, kept.tanh * SCALE)          # exactly the recorded action flies
    with pytest.raises(ValueError, match="not combined"):
        actor_action(out, SCALE, base=np.zeros((2, 2)), shield=turn_left)


def test_actor_policy_and_the_training_rollout_fly_one_head():
    """The residual pursuer a checkpoint flies (`ActorPolicy`, evaluation and the bridge) and the one a generation
    rollout flies (`policies.rollout.fly`) give the same first action in the same world (float32 rounding apart)."""
    trainer = Trainer(tiny(evader="scripted", init_actor="zero", residual_scale=0.5))
    with torch.no_grad():
        trainer.pop.add_(0.5 * torch.randn(trainer.pop.shape, generator=torch.Generator().manual_seed(2)))
    plan = trainer.rollout_plan()
    seen = []
    step = BatchedPursuitEnv.step

    def spy(env, actions):
        if not seen:
            seen.append((env.world.index(np.arange(env.world.batch_size)), np.array(actions)))
        return step(env, actions)

    BatchedPursuitEnv.step = spy
    try:
        fly(plan, np.arange(plan.n_worlds))
    finally:
        BatchedPursuitEnv.step = step
    world, flown = seen[0]
    cfg, U = plan.scenario, plan.scenario.n_pursuer_slots
    quiet = np.flatnonzero(plan.group != plan.noisy_group)      # no exploration noise in these worlds
    assert len(quiet)
    moved = False
    for w in quiet:
        actor = flat_to_actor_(plan.actors[plan.group[w]], Actor(OBS_DIM, ACTION_DIM))
        policy = ckpt.ActorPolicy(actor, residual_scale=plan.residual_scale)
        want = policy(world.index(np.array([w])), cfg)[0, :U]
        alive = world.alive[w, :U]
        assert np.allclose(flown[w, :U][alive], want[alive], rtol=1e-6, atol=1e-6)
        moved |= not np.allclose(want[alive], scripted.pursuers(world.index(np.array([w])), cfg)[0, :U][alive])
    assert moved                                              # the correction is not zero


def test_the_deterministic_head_is_independent_of_the_batch():
    cfg = ScenarioConfig()
    world = episode_worlds(cfg, 1000, 0, 5)
    actor = Actor(OBS_DIM, ACTION_DIM, torch.Generator().manual_seed(4))
    policy = ckpt.ActorPolicy(actor, residual_scale=0.5, residual_base="hunting")
    whole = policy(world, cfg)
    for i in range(5):
        assert np.array_equal(policy(world.index(np.array([i])), cfg)[0], whole[i])

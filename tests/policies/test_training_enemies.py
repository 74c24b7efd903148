"""The enemy-strength curriculum: which enemy each training world flies (policies/training_enemies.py), the
ladder's stages with the attackers, and the held-out split by enemy."""

import dataclasses

import numpy as np
import pytest

from policies.curriculum import Curriculum, Stage, direct_evader, ratio_ladder
from policies.enemies.feint import FeintingAttacker
from policies.enemies.planning import PlanningAttacker
from policies import scripted
from policies.training_enemies import (DIRECT, FEINTING, PLANNING, SCRIPTED, TrainingEnemies, draw_kinds,
                                       heldout_kinds)
from sim.config import ScenarioConfig
from sim.evaluate import episode_worlds


def test_ladder_puts_the_attackers_after_the_scripted_enemy_and_keeps_the_last_share():
    stages = ratio_ladder(1.0, 1.4, 0.2, direct_shares=(0.5,), strong_shares=(0.25, 0.5))
    assert stages == (Stage(1.0, 0.5), Stage(1.0), Stage(1.0, 0.0, 0.25), Stage(1.0, 0.0, 0.5),
                      Stage(1.2, 0.0, 0.5), Stage(1.4, 0.0, 0.5))
    # without attackers the ladder is the one every earlier run trained on
    assert ratio_ladder(1.0, 1.4, 0.2) == (Stage(1.0), Stage(1.2), Stage(1.4))
    cur = Curriculum(stages, threshold=0.6)
    for _ in range(3):
        cur.record(0.7)
    assert cur.stage == Stage(1.0, 0.0, 0.5)
    assert not cur.record(0.59) and cur.stage == Stage(1.0, 0.0, 0.5)     # the attackers hold it back


def test_stage_refuses_shares_that_do_not_add_up():
    with pytest.raises(ValueError, match="strong_share"):
        Stage(1.4, 0.0, 1.5)
    with pytest.raises(ValueError, match="at most 1"):
        Stage(1.4, 0.6, 0.5)


def test_draw_uses_one_uniform_per_world_and_without_attackers_draws_what_it_drew_before():
    u = np.random.default_rng(3).random(1000)
    kinds = draw_kinds(np.random.default_rng(3), 1000, 0.2, 0.4)
    # by hand: [0, 0.2) direct, [0.2, 0.4) planning, [0.4, 0.6) feinting, the rest scripted
    expect = np.where(u < 0.2, DIRECT, np.where(u < 0.4, PLANNING, np.where(u < 0.6, FEINTING, SCRIPTED)))
    np.testing.assert_array_equal(kinds, expect)
    old = np.random.default_rng(3).random(1000) < 0.2                     # the draw before the attackers
    np.testing.assert_array_equal(draw_kinds(np.random.default_rng(3), 1000, 0.2, 0.0) == DIRECT, old)
    assert not np.isin(draw_kinds(np.random.default_rng(3), 1000, 0.2, 0.0), [PLANNING, FEINTING]).any()


def test_heldout_split_is_in_fixed_blocks():
    np.testing.assert_array_equal(heldout_kinds(10, 0.2, 0.5),
                                  [DIRECT, DIRECT, PLANNING, FEINTING, PLANNING, FEINTING, PLANNING,
                                   SCRIPTED, SCRIPTED, SCRIPTED])
    np.testing.assert_array_equal(heldout_kinds(4, 0.0, 0.0), [SCRIPTED] * 4)


def test_mixed_worlds_fly_each_enemy_as_it_flies_alone():
    """A world's enemy does not depend on the others in the batch: each kind's rows equal that enemy flown on
    those worlds alone, over several steps (the attackers' per-episode plans included)."""
    from sim.step import step

    cfg = ScenarioConfig(speed_ratio=1.4)
    world = episode_worlds(cfg, 1000, 0, 8)
    kinds = np.array([SCRIPTED, PLANNING, FEINTING, DIRECT, PLANNING, SCRIPTED, FEINTING, PLANNING], np.int8)
    mixed = TrainingEnemies()
    alone = {PLANNING: PlanningAttacker(), FEINTING: FeintingAttacker()}
    for _ in range(5):
        got = mixed(world, cfg, kinds)
        for kind in (SCRIPTED, PLANNING, FEINTING, DIRECT):
            rows = np.flatnonzero(kinds == kind)
            sub = world.index(rows)
            if kind == SCRIPTED:
                want = scripted.evader(sub.read_only(), cfg)
            elif kind == DIRECT:
                want = direct_evader(sub, cfg)
            else:
                want = alone[kind](sub.read_only(), cfg)
            np.testing.assert_array_equal(got[rows], want[:, -1])
        actions = np.zeros(world.pos_m.shape)
        actions[:, -1] = got
        world, _ = step(world, actions, cfg)


def test_heldout_evaluation_reports_each_enemy():
    import torch

    from policies.fast_td3 import FastTD3, FastTD3Config, evaluate_heldout

    cfg = dataclasses.replace(FastTD3Config(), n_worlds=4)
    learner = FastTD3(cfg, ScenarioConfig().n_pursuer_slots, torch.Generator().manual_seed(0))
    held = evaluate_heldout(learner, ScenarioConfig(time_limit_s=20.0), Stage(1.4, 0.25, 0.5), 8, 20000,
                            cfg.gamma, cfg.reward_scale)
    assert {k: v[1] for k, v in held.by_enemy.items()} == {"direct": 2, "planning": 2, "feinting": 2,
                                                            "scripted": 2}
    assert sum(v[0] for v in held.by_enemy.values()) == held.captured

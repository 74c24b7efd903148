"""A generation's rollout is the same whatever the split of its worlds over workers."""

import numpy as np
import pytest
import torch

from policies import checkpoint as ckpt
from policies.networks import Actor
from policies.rollout import fly, merge
from sim.observe import ACTION_DIM, OBS_DIM
from policies.train import Trainer
from tests.policies.test_train import tiny


def _equal(a: dict, b: dict) -> None:
    assert sorted(a) == sorted(b)
    for k in a:
        assert np.array_equal(a[k], b[k]), k


@pytest.mark.parametrize("evader,demo", [("td3", 0), ("scripted", 1), ("checkpoint", 0)])
def test_any_split_of_the_worlds_gives_the_single_worker_result(evader, demo, tmp_path):
    if evader == "checkpoint":      # a frozen enemy actor
        actor = Actor(OBS_DIM, ACTION_DIM, torch.Generator().manual_seed(1))
        evader = str(ckpt.save(tmp_path / "evader.pt", ckpt.actor_payload(actor, "evader", tiny().scenario_config(),
                                                                          {})))
    t = Trainer(tiny(evader=evader, worlds_per_individual=2, td3_worlds=2, demo_worlds=demo,
                     evo={"population_size": 3, "memory_capacity": 64}))
    plan = t.rollout_plan()
    whole = fly(plan, np.arange(plan.n_worlds))
    assert len(whole["obs"]) > 0 and (evader != "td3" or len(whole["enemy_obs"]) > 0)
    assert (plan.evader is None) == (evader == "scripted")
    for n in (2, 3, plan.n_worlds):
        parts = [fly(plan, ids) for ids in np.array_split(np.arange(plan.n_worlds), n)]
        _equal(merge(parts[::-1]), whole)


def test_worlds_are_seeded_per_generation_group_and_episode():
    t = Trainer(tiny(evader="scripted", worlds_per_individual=2))
    plan = t.rollout_plan()
    a = fly(plan, np.arange(plan.n_worlds))
    assert len(np.unique(a["ret"])) == plan.n_worlds        # no two worlds alike
    t.generation = 1
    b = fly(t.rollout_plan(), np.arange(plan.n_worlds))
    assert not np.array_equal(a["ret"], b["ret"])


def test_scripted_evader_share_flies_those_worlds_against_the_scripted_enemy():
    import dataclasses
    t = Trainer(tiny(evader="td3", worlds_per_individual=4, td3_worlds=2, scripted_evader_share=0.5))
    plan = t.rollout_plan()
    mask = plan.scripted_evader
    for g in range(plan.n_groups):                       # the first half of every group's worlds
        n = int((plan.group == g).sum())
        assert list(mask[plan.group == g]) == [i < n // 2 for i in range(n)]
    mixed = fly(plan, np.arange(plan.n_worlds))
    scripted_only = fly(dataclasses.replace(plan, evader=None, evader_noisy=False), np.arange(plan.n_worlds))
    pop = mask & (plan.group < plan.n_groups - 1)        # population worlds (no exploration noise)
    assert np.array_equal(mixed["ret"][pop], scripted_only["ret"][pop])
    assert np.array_equal(mixed["outcome"][pop], scripted_only["outcome"][pop])
    assert len(mixed["enemy_obs"]) > 0 and not mask[mixed["enemy_world"]].any()   # it learns from its own worlds


def _frozen_enemy(tmp_path, name: str, seed: int) -> str:
    actor = Actor(OBS_DIM, ACTION_DIM, torch.Generator().manual_seed(seed))
    return str(ckpt.save(tmp_path / name, ckpt.actor_payload(actor, "evader", tiny().scenario_config(), {})))


def test_more_evaders_take_turns_and_each_world_meets_its_own_enemy(tmp_path):
    """With two frozen enemies (the second through the safety layer) and a scripted share, every world flies as it
    would against its own enemy alone; the validation meets each enemy by name."""
    import dataclasses
    first, second = _frozen_enemy(tmp_path, "a.pt", 1), _frozen_enemy(tmp_path, "b.pt", 2)
    t = Trainer(tiny(evader=first, more_evaders=[second + "+safety"], worlds_per_individual=6, td3_worlds=2,
                     scripted_evader_share=0.34))
    plan = t.rollout_plan()
    assert plan.evader.shape[0] == 2 and plan.evader_safety == (False, True)
    own = ~plan.scripted_evader
    for g in range(plan.n_groups):                      # the enemies alternate over each group's own worlds
        rows = (plan.group == g) & own
        assert list(plan.evader_index[rows]) == [i % 2 for i in range(rows.sum())]
    mixed = fly(plan, np.arange(plan.n_worlds))
    for k, safety in ((0, False), (1, True)):
        alone = dataclasses.replace(plan, evader=plan.evader[k], evader_index=None, evader_safety=safety)
        solo = fly(alone, np.arange(plan.n_worlds))
        rows = own & (plan.evader_index == k)
        assert rows.any()
        assert np.array_equal(mixed["ret"][rows], solo["ret"][rows])
        assert np.array_equal(mixed["outcome"][rows], solo["outcome"][rows])
    # the two enemies fly differently on the same worlds (else the test above could not fail)
    a, b = (fly(dataclasses.replace(plan, evader=plan.evader[k], evader_index=None, evader_safety=bool(k)),
                np.arange(plan.n_worlds)) for k in (0, 1))
    assert not np.array_equal(a["ret"][own], b["ret"][own])
    parts = [fly(plan, ids) for ids in np.array_split(np.arange(plan.n_worlds), 3)]
    _equal(merge(parts[::-1]), mixed)
    assert list(t.validation_evaders()) == ["a ", "b+safety ", "scripted enemy "]


def test_more_evaders_config_errors():
    from sim.config import ConfigError
    with pytest.raises(ConfigError, match="more_evaders needs evader"):
        tiny(evader="td3", more_evaders=["x.pt"])
    with pytest.raises(ConfigError, match="more_evaders entry 'scripted'"):
        tiny(evader="x.pt", more_evaders=["scripted"])
    with pytest.raises(ConfigError, match="expected a list of strings"):
        TrainConfig_from({"evader": "x.pt", "more_evaders": [1.4]})


def TrainConfig_from(train: dict):
    from policies.config import TrainConfig
    from tests.policies.test_train import TINY
    return TrainConfig.from_dict({**TINY, **train})


def test_the_attackers_share_the_worlds_and_any_split_gives_the_same_flights():
    """`attacker_share`: the first half of every group's worlds flies the planning and feinting attackers (in turn),
    the rest the scripted enemy; a world flies as it would against its own enemy alone, and the population, which
    flies common worlds, meets the same attacker world for world, whatever the split."""
    import dataclasses
    from policies.training_enemies import FEINTING, PLANNING, SCRIPTED
    t = Trainer(tiny(evader="scripted", attacker_share=0.5, worlds_per_individual=4, td3_worlds=2, demo_worlds=2,
                     residual_scale=0.25, residual_base="guard", init_actor="zero",
                     evo={"population_size": 3, "memory_capacity": 64}))
    plan = t.rollout_plan()
    for g in range(plan.n_groups + 1):
        assert list(plan.enemy_kind[plan.group == g]) == {4: [PLANNING, FEINTING, SCRIPTED, SCRIPTED],
                                                          2: [PLANNING, SCRIPTED]}[int((plan.group == g).sum())]
    whole = fly(plan, np.arange(plan.n_worlds))
    for n in (2, 5, plan.n_worlds):
        parts = [fly(plan, ids) for ids in np.array_split(np.arange(plan.n_worlds), n)]
        _equal(merge(parts[::-1]), whole)
    # a zero residual flies the base: the population's common worlds end alike against the same enemy
    pop = plan.group < plan.n_groups - 1
    by_member = whole["ret"][pop].reshape(3, 4)
    assert np.array_equal(by_member[0], by_member[1]) and np.array_equal(by_member[0], by_member[2])
    scripted_only = fly(dataclasses.replace(plan, enemy_kind=None), np.arange(plan.n_worlds))
    same = plan.enemy_kind == SCRIPTED
    assert np.array_equal(whole["ret"][same], scripted_only["ret"][same])
    assert not np.array_equal(whole["ret"][~same], scripted_only["ret"][~same])
    assert set(t.validation_evaders()) == {"scripted enemy ", "planning ", "feinting "}
    with pytest.raises(ValueError, match="evader = None"):
        fly(dataclasses.replace(plan, evader=torch.zeros(t.layout.n_params)), np.arange(2))


def test_the_attacker_share_needs_the_scripted_enemy():
    from sim.config import ConfigError
    with pytest.raises(ConfigError, match="attacker_share needs evader = 'scripted'"):
        tiny(evader="td3", attacker_share=0.5)
    with pytest.raises(ConfigError, match="attacker_share = 1.5"):
        tiny(evader="scripted", attacker_share=1.5)

"""Training in the imperfect world (`[air]`, domain randomisation): the rollouts fly in it, split any way, and
still air is the old rollout."""

import numpy as np
import pytest

from policies.config import TrainConfig
from policies.rollout import fly, merge
from policies.train import Trainer
from sim.config import ConfigError
from tests.policies.test_train import TINY

AIR = {"wind_m_s": [0.0, 2.0], "gust_m_s": [0.0, 0.5], "gps_noise_m": [0.0, 1.0], "latency_s": [0.0, 0.3],
       "loss": 0.1}


def _plan(**kw):
    trainer = Trainer(TrainConfig.from_dict({**TINY, "algo": "gm-td3", "evader": "scripted", "init_actor": "zero",
                                             "residual_scale": 0.25, "residual_base": "hunting", "demo_worlds": 1,
                                             **kw}))
    return trainer.rollout_plan()


def test_an_air_table_flies_the_rollouts_in_it_and_any_split_gives_the_same_part():
    plan = _plan(air=AIR)
    assert plan.air is not None and plan.air.wind_m_s == (0.0, 2.0)
    whole = fly(plan, np.arange(plan.n_worlds))
    ids = np.arange(plan.n_worlds)
    split = merge([fly(plan, part) for part in np.array_split(ids, 2)])
    for key in whole:
        np.testing.assert_array_equal(whole[key], split[key])
    still = fly(_plan(), ids)
    assert still["obs"].shape[1] == whole["obs"].shape[1]
    assert not np.array_equal(still["obs"][:50], whole["obs"][:50])   # the pursuers saw another world


def test_an_empty_or_all_off_air_table_is_still_air():
    ids = None
    for air in ({}, {"wind_m_s": 0.0}):
        plan = _plan(air=air)
        assert plan.air is None
        ids = np.arange(plan.n_worlds)
    np.testing.assert_array_equal(fly(_plan(air={"loss": 0.0}), ids)["obs"], fly(_plan(), ids)["obs"])


def test_a_bad_air_table_is_a_config_error():
    with pytest.raises(ConfigError, match="unknown"):
        _plan(air={"wind": 2.0})
    with pytest.raises(ConfigError, match="loss"):
        _plan(air={"loss": 1.5})

"""The committed checkpoints under policies/pretrained/ load against today's observation spec and fly."""

from pathlib import Path

import numpy as np
import pytest

from policies import checkpoint as ckpt
from policies import scripted
from sim.config import ScenarioConfig
from sim.evaluate import evaluate
from sim.observe import OBS_DIM

PRETRAINED = Path(__file__).resolve().parents[2] / "policies" / "pretrained"


@pytest.mark.parametrize("name", ["gm_td3_pursuer.pt", "imitation_pursuer.pt", "residual_pursuer.pt",
                                  "residual_hunting_pursuer.pt", "residual_hunting_three_enemies_pursuer.pt"])
def test_committed_pursuer_loads_and_flies(name):
    cfg = ScenarioConfig(time_limit_s=20.0)
    policy = ckpt.load_actor_policy(PRETRAINED / name, cfg)   # refuses another observation spec
    assert policy.actor.obs_dim == OBS_DIM
    report = evaluate(cfg, policy, scripted.evader, 8, 1000)
    assert report.episodes == 8
    assert np.isfinite(report.mean_pursuers_lost)


@pytest.mark.parametrize("name, safety", [("cotrained_evader.pt", False), ("cotrained_safe_evader.pt", True)])
def test_committed_cotrained_enemy_loads_and_flies(name, safety):
    cfg = ScenarioConfig(time_limit_s=20.0)
    enemy = ckpt.load_actor_policy(PRETRAINED / name, cfg)
    assert enemy.role == "evader" and enemy.safety == safety     # trained through the layer: flown through it
    report = evaluate(cfg, scripted.pursuers, enemy, 8, 1000)
    assert report.episodes == 8


@pytest.mark.parametrize("name", ["gm_td3.toml", "comparison.toml", "cotrained.toml", "cotrained_safe.toml",
                                  "residual.toml", "residual_comparison.toml", "residual_hunting.toml",
                                  "residual_hunting_comparison.toml", "residual_hunting_mixed.toml",
                                  "residual_hunting_three_enemies.toml",
                                  "residual_hunting_three_enemies_comparison.toml"])
def test_committed_training_configs_load(name):
    from policies.config import TrainConfig
    cfg = TrainConfig.load(PRETRAINED / name)
    assert cfg.algo == "gm-td3" and cfg.td3.reward_scale == 0.02
    assert (cfg.residual_scale > 0) == name.startswith("residual")


def _committed_residual(config: str) -> tuple[float, str]:
    """The scale and base in the config that trains a committed residual checkpoint (the two must agree)."""
    from policies.config import TrainConfig
    cfg = TrainConfig.load(PRETRAINED / config)
    assert 0 < cfg.residual_scale < 1
    return cfg.residual_scale, cfg.residual_base


@pytest.mark.parametrize("name, config", [("residual_pursuer.pt", "residual.toml"),
                                          ("residual_hunting_pursuer.pt", "residual_hunting.toml"),
                                          ("residual_hunting_three_enemies_pursuer.pt",
                                           "residual_hunting_three_enemies.toml")])
def test_committed_residual_pursuer_is_a_correction_on_its_base(name, config):
    from policies.residual import base_pursuit
    from tests.policies.test_hunting import _standing_off
    cfg = ScenarioConfig()
    policy = ckpt.load_actor_policy(PRETRAINED / name, cfg)
    assert (policy.residual_scale, policy.residual_base) == _committed_residual(config)
    base = base_pursuit(policy.residual_base)
    # worlds where a hunter is out (the hunting base differs from the scripted pursuit there)
    world = _standing_off(cfg, 16, 5, step=400, outside_m=200.0).read_only()
    U = world.n_pursuer_slots
    scale = ckpt.action_scale(cfg)
    # within the residual scale (tanh units) of the base's action wherever that is not clipped at a limit
    gap = np.abs(policy(world, cfg)[:, :U] / scale - base(world, cfg)[:, :U] / scale)
    assert gap.max() <= policy.residual_scale + 1e-9 and gap.max() > 0
    if policy.residual_base == "hunting":
        off_base = np.abs(policy(world, cfg)[:, :U] / scale - scripted.pursuers(world, cfg)[:, :U] / scale)
        assert off_base.max() > policy.residual_scale      # the hunter's action is not the ring's


def test_the_default_pursuit_policy_is_the_committed_residual_one_on_the_hunting_base():
    from policies.loader import PRETRAINED as SHIPPED, default_spec, load_policy
    assert SHIPPED["pursuers"] == PRETRAINED / "residual_hunting_three_enemies_pursuer.pt"
    assert default_spec("pursuers") == "pretrained"
    assert default_spec("evader") == "scripted"           # no enemy is shipped as a default
    policy = load_policy(default_spec("pursuers"), ScenarioConfig(), "pursuers")
    assert (policy.residual_scale, policy.residual_base) == _committed_residual("residual_hunting_three_enemies.toml")
    assert policy.role == "pursuer"


def test_a_spec_is_named_by_its_checkpoint_stem_keeping_the_safety_layer():
    from policies.loader import spec_name
    assert spec_name("policies/pretrained/cotrained_evader.pt+safety") == "cotrained_evader+safety"
    assert spec_name(str(PRETRAINED / "cotrained_safe_evader.pt")) == "cotrained_safe_evader"
    assert spec_name("scripted") == "scripted"
    assert spec_name("policies.scripted:evader") == "policies.scripted:evader"   # not a path: as given

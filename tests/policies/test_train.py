"""Tiny end-to-end runs: resume equals an uninterrupted run; `swarm train` for each algorithm."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from policies import checkpoint as ckpt
from policies.config import TrainConfig
from policies.evolution import EvoConfig
from policies.networks import Actor
from policies import scripted
from policies.train import Trainer, train
from sim.evaluate import evaluate
from sim.config import ConfigError
from sim.observe import ACTION_DIM, OBS_DIM

TINY = {
    "episodes": 9, "worlds_per_individual": 1, "td3_worlds": 1, "grad_steps_per_generation": 6,
    "warmup_transitions": 32, "replay_capacity": 4000, "checkpoint_every": 1, "validation_episodes": 4,
    "evo": {"population_size": 2, "memory_capacity": 64, "sensitivity_samples": 16, "mmd_steps": 2,
            "mmd_batch_size": 16},
    "td3": {"batch_size": 16},
    "scenario": {"time_limit_s": 20.0, "n_pursuers_min": 2, "n_pursuers_max": 3},
}

TINY_TOML = """
[train]
episodes = 6
worlds_per_individual = 1
td3_worlds = 1
grad_steps_per_generation = 4
warmup_transitions = 16
replay_capacity = 2000
validation_episodes = 2
[evo]
population_size = 2
memory_capacity = 32
sensitivity_samples = 8
mmd_steps = 2
mmd_batch_size = 8
[td3]
batch_size = 8
[scenario]
time_limit_s = 10.0
n_pursuers_min = 2
n_pursuers_max = 3
"""


def tiny(algo="gm-td3", **kw):
    return TrainConfig.from_dict({**TINY, "algo": algo, **kw})


def test_resume_equals_uninterrupted(tmp_path):
    cfg = tiny(evader="td3")
    full = train(cfg, tmp_path / "full", log=lambda s: None)
    part_cfg = tiny(evader="td3", episodes=3 * 2)        # stops after 2 generations (3 worlds each)...
    train(part_cfg, tmp_path / "part", log=lambda s: None)
    state = ckpt.load(tmp_path / "part" / "state.pt")
    state["config"] = cfg.to_dict()                      # ...as if the full run had been killed there
    ckpt.save(tmp_path / "part" / "state.pt", state)
    resumed = train(cfg, tmp_path / "part", resume=True, log=lambda s: None)
    assert resumed.generation == full.generation == 3
    assert torch.equal(resumed.pop, full.pop)
    for a, b in zip(resumed.pursuer.critic.parameters(), full.pursuer.critic.parameters()):
        assert torch.equal(a, b)
    for a, b in zip(resumed.enemy.actor.parameters(), full.enemy.actor.parameters()):
        assert torch.equal(a, b)
    m_full = [json.loads(x) for x in (tmp_path / "full" / "metrics.jsonl").read_text().splitlines()]
    m_res = [json.loads(x) for x in (tmp_path / "part" / "metrics.jsonl").read_text().splitlines()]
    strip = lambda m: {k: v for k, v in m.items() if not k.startswith("time/") and "per_s" not in k}
    assert [strip(m) for m in m_full] == [strip(m) for m in m_res]


def test_resume_refuses_a_changed_config(tmp_path):
    train(tiny(evader="scripted", episodes=3), tmp_path / "r", log=lambda s: None)
    with pytest.raises(ckpt.CheckpointError, match="different config"):
        train(tiny(evader="scripted", episodes=3, seed=5), tmp_path / "r", resume=True, log=lambda s: None)


def test_dead_and_absent_pursuers_add_no_transitions():
    t = Trainer(tiny(evader="scripted"))
    t.rollout()
    n = len(t.replay)
    assert n > 0
    # every stored observation came from an alive pursuer: alive UAVs never observe all zeros
    assert (np.abs(t.replay.obs[:n]).sum(axis=1) > 0).all()


def test_unknown_keys_are_errors():
    from sim.config import ConfigError
    with pytest.raises(ConfigError, match="unknown key"):
        TrainConfig.from_dict({"episode": 3})
    with pytest.raises(ConfigError, match="unknown key"):
        TrainConfig.from_dict({"evo": {"beta": 1.0}})
    with pytest.raises(ConfigError, match="algo"):
        TrainConfig(algo="ppo")


@pytest.mark.parametrize("algo", ["td3", "ga-td3", "gm-td3"])
def test_swarm_train_end_to_end(tmp_path, algo):
    conf = tmp_path / "tiny.toml"
    conf.write_text(TINY_TOML)
    out = tmp_path / algo
    cmd = [sys.executable, "-m", "swarm.cli", "train", "--algo", algo, "--config", str(conf), "--out", str(out),
           "--evader", "scripted", "--seed", "3", "--no-progress"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=Path(__file__).parents[2])
    assert res.returncode == 0, res.stderr
    assert (out / "pursuer.pt").exists() and (out / "state.pt").exists()
    lines = (out / "metrics.jsonl").read_text().splitlines()
    assert len(lines) >= 2 and "charts/env_steps_per_s" in json.loads(lines[-1])


def test_mixed_speed_ratios_fly_every_ratio_each_generation():
    cfg = TrainConfig.from_dict({**TINY, "speed_ratios": [1.4, 4.0], "mix_speed_ratios": True, "demo_worlds": 1})
    trainer = Trainer(cfg)
    plans = [trainer.rollout_plan(j) for j in range(2)]
    assert [p.scenario.speed_ratio for p in plans] == [1.4, 4.0]
    assert not set(plans[0].episode) & set(plans[1].episode)          # each world has its own seed
    record = trainer.run_generation()
    assert record["episodes"] == 2 * plans[0].n_worlds
    assert {"charts/success_ratio_1.4", "charts/success_ratio_4"} <= set(record)
    assert "charts/speed_ratio" not in record


@pytest.mark.parametrize("common", [True, False])
def test_common_worlds_give_the_population_the_same_draw(common):
    trainer = Trainer(tiny(evader="scripted", worlds_per_individual=2, common_worlds=common))
    trainer.pop[1] = trainer.pop[0]                                   # two identical individuals
    roll = trainer.rollout()
    same = roll["fitness"][0] == roll["fitness"][1]
    assert same == common                # same actor, same worlds: same fitness; own worlds: a different one
    plan = trainer.rollout_plan()
    td3_rows = plan.group == plan.n_groups - 1
    assert (plan.seed_group[td3_rows] != 0).all() if common else plan.seed_group is None


def test_a_carried_elite_is_ranked_by_its_mean_fitness():
    trainer = Trainer(tiny(evader="scripted", sync_period=1000))
    trainer.run_generation()
    assert trainer.fit_count[0] == 1 and (trainer.fit_count[1:] == 0).all()
    first = trainer.fit_sum[0]
    trainer.run_generation()
    if trainer.fit_count[0] == 2:        # the elite kept its place: its history is both generations
        assert trainer.fit_sum[0] != first
    # a history of bad generations outweighs one good draw: the elite loses its place to the child
    trainer.fit_sum[0], trainer.fit_count[0] = -1e6, 100
    elite = trainer.pop[0].clone()
    trainer.run_generation()
    assert not torch.equal(trainer.pop[0], elite) and trainer.fit_count[0] == 1


def test_champion_is_validated_at_every_training_speed_ratio(tmp_path):
    trainer = Trainer(tiny(evader="scripted", speed_ratios=[1.4, 3.0], validation_candidates=2))
    name, actor, scores = trainer.choose_champion()
    assert set(scores) == {"td3", "elite", "rank2"}
    for s in scores.values():
        assert set(s["by_ratio"]) == {"1.4", "3"}
        assert s["success"] == pytest.approx(np.mean([v["success"] for v in s["by_ratio"].values()]))
    assert scores[name]["success"] == max(s["success"] for s in scores.values())


def test_vs_scripted_rule_picks_the_largest_worst_ratio_margin():
    trainer = Trainer(tiny(evader="scripted", speed_ratios=[1.4, 3.0], validation_candidates=2,
                           validation_rule="vs_scripted"))
    name, actor, scores = trainer.choose_champion()
    assert name != "scripted" and "scripted" in scores
    base = scores["scripted"]["by_ratio"]
    for cand in ("td3", "elite", "rank2"):
        margins = [scores[cand]["by_ratio"][r]["success"] - base[r]["success"] for r in ("1.4", "3")]
        assert scores[cand]["margin_vs_scripted"] == pytest.approx(min(margins))
    assert scores[name]["margin_vs_scripted"] == max(scores[c]["margin_vs_scripted"] for c in ("td3", "elite", "rank2"))
    from sim.config import ConfigError
    with pytest.raises(ConfigError, match="validation_rule"):
        tiny(validation_rule="best")


def test_vs_base_rule_measures_the_margin_over_the_residual_base():
    """On the hunting base the reference is the hunting pursuit, not the ring: its scores are the hunting
    pursuit's own on the same validation episodes."""
    from policies import hunting
    cfg = tiny(evader="scripted", speed_ratios=[1.4], validation_candidates=1, validation_rule="vs_base",
               residual_scale=0.1, residual_base="hunting", init_actor="zero")
    trainer = Trainer(cfg)
    name, actor, scores = trainer.choose_champion()
    assert "base (hunting)" in scores and "scripted" not in scores and name in ("td3", "elite")
    direct = evaluate(trainer.scenario.replace(speed_ratio=1.4), hunting.pursuers, scripted.evader,
                      cfg.validation_episodes, cfg.validation_seed)
    assert scores["base (hunting)"]["by_ratio"]["1.4"]["success"] == pytest.approx(float(direct.success.rate))
    for cand in ("td3", "elite"):
        assert scores[cand]["margin_vs_base"] == pytest.approx(
            scores[cand]["by_ratio"]["1.4"]["success"] - scores["base (hunting)"]["by_ratio"]["1.4"]["success"])


def test_validation_flies_against_both_enemies_with_a_scripted_share():
    trainer = Trainer(tiny(evader="td3", scripted_evader_share=0.5, speed_ratios=[1.4, 3.0]))
    name, actor, scores = trainer.choose_champion()
    assert set(scores[name]["by_ratio"]) == {"td3 enemy 1.4", "td3 enemy 3", "scripted enemy 1.4", "scripted enemy 3"}
    from sim.config import ConfigError
    with pytest.raises(ConfigError, match="scripted_evader_share"):
        tiny(evader="scripted", scripted_evader_share=0.5)


def test_a_frozen_enemy_shares_the_worlds_with_the_scripted_one(tmp_path):
    import dataclasses
    from policies.rollout import fly
    enemy = tmp_path / "enemy.pt"
    ckpt.save(enemy, ckpt.actor_payload(Trainer(tiny(evader="td3")).enemy.actor, "evader", tiny().scenario_config()))
    trainer = Trainer(tiny(evader=str(enemy), scripted_evader_share=0.5, worlds_per_individual=4, td3_worlds=2))
    plan = trainer.rollout_plan()
    assert plan.scripted_evader is not None and plan.scripted_evader.any() and not plan.scripted_evader.all()
    mixed = fly(plan, np.arange(plan.n_worlds))
    scripted_only = fly(dataclasses.replace(plan, evader=None), np.arange(plan.n_worlds))
    frozen_only = fly(dataclasses.replace(plan, scripted_evader=None), np.arange(plan.n_worlds))
    pop = plan.group < plan.n_groups - 1                 # population worlds (no exploration noise)
    mask = plan.scripted_evader
    assert np.array_equal(mixed["ret"][pop & mask], scripted_only["ret"][pop & mask])
    assert np.array_equal(mixed["ret"][pop & ~mask], frozen_only["ret"][pop & ~mask])
    assert not np.array_equal(mixed["ret"][pop], frozen_only["ret"][pop])
    assert set(trainer.validation_evaders()) == {"frozen enemy ", "scripted enemy "}
    assert set(Trainer(tiny(evader=str(enemy))).validation_evaders()) == {""}


def test_a_zero_residual_actor_flies_the_scripted_pursuit():
    from policies import scripted
    from sim.config import ScenarioConfig
    from sim.evaluate import episode_worlds
    trainer = Trainer(tiny(evader="scripted", init_actor="zero", residual_scale=0.5))
    cfg = ScenarioConfig(n_pursuers_max=3, n_pursuers_min=2)
    world = episode_worlds(cfg, 1000, 0, 6)
    U = world.n_pursuer_slots
    for actor in [trainer.pursuer.actor, *trainer.candidates().values()]:
        residual = ckpt.ActorPolicy(actor, residual_scale=0.5)(world, cfg)[:, :U]
        assert np.allclose(residual, scripted.pursuers(world, cfg)[:, :U])
    # every individual outputs 0, but keeps its own random hidden layers
    assert not torch.equal(trainer.pop[0], trainer.pop[1])
    # a non-zero correction moves the action, clipped to the limits
    actor = trainer.candidates()["elite"]
    with torch.no_grad():
        actor.net[-1].bias.fill_(10.0)                       # tanh -> 1: +0.5 of the range on both actions
    moved = ckpt.ActorPolicy(actor, residual_scale=0.5)(world, cfg)[:, :U] / ckpt.action_scale(cfg)
    base = scripted.pursuers(world, cfg)[:, :U] / ckpt.action_scale(cfg)
    assert np.allclose(moved, np.clip(base + 0.5, -1.0, 1.0))


def test_residual_checkpoints_carry_their_scale(tmp_path):
    cfg = tiny(evader="scripted", init_actor="zero", residual_scale=0.5, episodes=3)
    train(cfg, tmp_path / "run", log=lambda s: None)
    policy = ckpt.load_actor_policy(tmp_path / "run" / "pursuer.pt", cfg.scenario_config())
    assert policy.residual_scale == 0.5
    # a plain checkpoint (and every one written before the option) loads as a plain policy
    train(tiny(evader="scripted", episodes=3), tmp_path / "plain", log=lambda s: None)
    assert ckpt.load_actor_policy(tmp_path / "plain" / "pursuer.pt", cfg.scenario_config()).residual_scale == 0.0


def test_residual_transitions_keep_the_actor_output_and_demos_none():
    from policies.rollout import fly
    trainer = Trainer(tiny(evader="scripted", init_actor="zero", residual_scale=0.5, demo_worlds=1))
    plan = trainer.rollout_plan()
    part = fly(plan, np.arange(plan.n_worlds))
    group = plan.group[part["world"]]
    noisy = group == plan.noisy_group
    # zero actors: the stored action (the correction) is 0 everywhere but the TD3 actor's exploration noise, and
    # 0 in the demonstrations (which fly the scripted action itself)
    assert noisy.any() and (group == plan.n_groups).any()
    assert np.all(part["act"][~noisy] == 0.0)
    assert np.abs(part["act"][noisy]).max() > 0
    # without the option a demonstration stores the scripted action itself
    plain = Trainer(tiny(evader="scripted", demo_worlds=1))
    plain_plan = plain.rollout_plan()
    plain_part = fly(plain_plan, np.arange(plain_plan.n_worlds))
    assert np.abs(plain_part["act"][plain_plan.group[plain_part["world"]] == plain_plan.n_groups]).max() > 0


def test_residual_config_errors():
    from sim.config import ConfigError
    with pytest.raises(ConfigError, match="residual_scale"):
        tiny(residual_scale=3.0)
    with pytest.raises(ConfigError, match="init_actor = 'zero'"):
        tiny(residual_scale=0.5, init_actor="imitation")


def test_residual_base_errors():
    with pytest.raises(ConfigError, match="residual_base = 'orbit'"):
        tiny(residual_scale=0.5, init_actor="zero", residual_base="orbit")
    with pytest.raises(ConfigError, match="needs residual_scale > 0"):
        tiny(residual_base="hunting")


def test_a_residual_on_the_hunting_base_flies_it_and_its_checkpoint_says_so(tmp_path):
    """A zero actor on the hunting base flies the hunting pursuit (which differs from the scripted one where a
    hunter is out); the base travels in the rollout plan and the checkpoint."""
    from policies import hunting, scripted
    from tests.policies.test_hunting import _standing_off
    cfg = tiny(evader="scripted", init_actor="zero", residual_scale=0.5, residual_base="hunting", episodes=3,
               demo_worlds=1)
    scenario = cfg.scenario_config().replace(n_pursuers_min=5, n_pursuers_max=5)
    world = _standing_off(scenario, 6, 5, step=400).read_only()
    assert hunting.hunters(world, scenario).any()
    assert not np.allclose(hunting.pursuers(world, scenario), scripted.pursuers(world, scenario))
    trainer = Trainer(cfg)
    actor = trainer.candidates()["elite"]
    flown = ckpt.ActorPolicy(actor, residual_scale=0.5, residual_base="hunting")(world, scenario)
    U = world.n_pursuer_slots
    np.testing.assert_allclose(flown[:, :U], hunting.pursuers(world, scenario)[:, :U])
    assert trainer.rollout_plan().residual_base == "hunting"
    train(cfg, tmp_path / "run", log=lambda s: None)
    policy = ckpt.load_actor_policy(tmp_path / "run" / "pursuer.pt", cfg.scenario_config())
    assert policy.residual_base == "hunting" and policy.base is hunting.pursuers
    # a checkpoint naming a base this code does not have is refused with its path
    payload = ckpt.load(tmp_path / "run" / "pursuer.pt", kind="actor")
    payload["residual_base"] = "orbit"
    ckpt.save(tmp_path / "odd.pt", payload)
    with pytest.raises(ckpt.CheckpointError, match="odd.pt: residual base 'orbit'"):
        ckpt.load_actor_policy(tmp_path / "odd.pt", cfg.scenario_config())


def test_evader_safety_flies_the_enemy_through_the_layer_and_is_saved(tmp_path):
    from policies.rollout import fly
    from sim.world import Outcome
    scenario = {"time_limit_s": 60.0, "n_pursuers_min": 2, "n_pursuers_max": 3, "speed_ratio": 4.0}
    actor = Actor(OBS_DIM, ACTION_DIM)
    with torch.no_grad():                   # an enemy that flies on at full speed, hardly turning
        last = [m for m in actor.modules() if isinstance(m, torch.nn.Linear)][-1]
        last.weight.zero_()
        last.bias.copy_(torch.tensor([3.0, 0.2]))
    enemy = ckpt.save(tmp_path / "enemy.pt", ckpt.actor_payload(actor, "evader", tiny(scenario=scenario).scenario_config()))
    lost = {}
    for spec in (str(enemy), f"{enemy}+safety"):
        trainer = Trainer(tiny(evader=spec, worlds_per_individual=8, td3_worlds=2, scenario=scenario))
        plan = trainer.rollout_plan()
        assert plan.evader_safety == spec.endswith("+safety")
        lost[spec] = int((fly(plan, np.arange(plan.n_worlds))["outcome"] == Outcome.EVADER_LOST).sum())
        assert getattr(trainer.validation_evaders()[""], "safety") == plan.evader_safety
    assert lost[str(enemy)] >= 12 and lost[f"{enemy}+safety"] == 0
    # a co-trained enemy trained through the layer says so, and is flown through it when loaded
    train(tiny(evader="td3", evader_safety=True, episodes=3), tmp_path / "run", log=lambda s: None)
    assert ckpt.load(tmp_path / "run" / "evader.pt", kind="actor")["safety_layer"] is True
    assert ckpt.load_actor_policy(tmp_path / "run" / "evader.pt", tiny().scenario_config()).safety
    with pytest.raises(ConfigError, match="evader_safety"):
        tiny(evader="scripted", evader_safety=True)

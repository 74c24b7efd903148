"""GM-TD3 on the FastTD3 core (policies/gm_td3.py): reproducibility, the population's slices of the worlds, the two
switches, population_size 0 as the FastTD3 update path, and a checkpoint `swarm eval` can fly."""

import dataclasses

import numpy as np
import pytest
import torch

import policies.evolution as evolution
from policies import checkpoint as ckpt
from policies.evolution import EvoConfig
from policies.fast_td3 import FastTD3Config, Run
from policies.gm_td3 import GMTD3, GMTD3Config, mmd_term, train, world_owners
from sim.config import ScenarioConfig


@pytest.fixture(autouse=True)
def _one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


SHORT = ScenarioConfig().replace(time_limit_s=15.0)       # 30-step episodes: a generation is seconds


def _cfg(population_size=3, mmd=True, stable_mutation=True, **gm) -> GMTD3Config:
    fast = FastTD3Config(seed=3, n_worlds=12, batch_size=64, actor_batch_size=64, learning_starts=100,
                         replay_capacity=20_000, eval_episodes=3, critic_hidden=(32, 32), n_step=3)
    evo = EvoConfig(population_size=population_size, mmd=mmd, stable_mutation=stable_mutation, memory_capacity=64,
                    sensitivity_samples=16, mmd_steps=2, mmd_batch_size=32)
    base = dict(fast=fast, evo=evo, env_steps=60, generation_steps=30, validation_episodes=3, inject_every=1)
    base.update(gm)
    return GMTD3Config(**base)


def _weights(run: GMTD3) -> dict:
    return {**{f"actor.{k}": v.clone() for k, v in run.learner.actor.state_dict().items()},
            **{f"critic.{k}": v.clone() for k, v in run.learner.critic.state_dict().items()}, "pop": run.pop.clone()}


def test_same_seed_same_budget_same_weights(tmp_path):
    """Two runs of one config and seed (train() end to end, evaluations and selection included) write the same
    actor; a different seed does not."""
    cfg = _cfg()
    paths = []
    for name, c in (("a", cfg), ("b", cfg),
                    ("c", dataclasses.replace(cfg, fast=dataclasses.replace(cfg.fast, seed=4)))):
        train(c, tmp_path / name, log=lambda s: None, scenario=SHORT)
        paths.append(tmp_path / name / "pursuer.pt")
    a, b, c = (ckpt.load(p, kind="actor")["actor"] for p in paths)
    assert a.keys() == b.keys()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not all(torch.equal(a[k], c[k]) for k in a)
    meta = ckpt.load(paths[0], kind="actor")["meta"]
    assert meta["algo"] == "gm-td3" and meta["seed"] == 3 and meta["budget_env_steps"] == 60
    assert meta["config"]["evo"]["population_size"] == 3 and meta["env_steps"] == 60
    assert "git_commit" in meta and meta["stopped_by"] == "env_steps"
    # a plain Actor checkpoint that swarm eval flies
    policy = ckpt.load_actor_policy(paths[0], ScenarioConfig())
    from sim.scenario import sample_worlds
    world = sample_worlds(ScenarioConfig(), np.random.default_rng(0), 2)
    assert np.isfinite(policy(world, ScenarioConfig())).all()


@pytest.mark.parametrize("n_worlds,k,share", [(256, 6, 0.25), (12, 3, 0.25), (10, 4, 0.5), (7, 6, 0.0),
                                              (100, 0, 0.25), (33, 5, 0.9)])
def test_population_slices_cover_every_world_once(n_worlds, k, share):
    owner = world_owners(n_worlds, k, share)
    assert owner.shape == (n_worlds,)
    slices = [np.flatnonzero(owner == m) for m in range(k + 1)]
    flat = np.concatenate(slices)
    assert np.array_equal(np.sort(flat), np.arange(n_worlds))       # each world once, none left out
    assert all(len(s) >= 1 for s in slices)                          # every member (and the RL actor) flies
    if k:
        sizes = [len(s) for s in slices[:k]]
        assert max(sizes) - min(sizes) <= 1


def test_slices_too_few_worlds():
    with pytest.raises(ValueError):
        world_owners(4, 4, 0.25)


def test_members_fly_their_own_worlds():
    """World b's pursuers get the actions of member owner[b]: change one member and only its worlds change."""
    run = GMTD3(_cfg())
    own = run.obs[:, :run.U]
    before = run.member_actions(own)
    run.pop[1] += 0.5
    after = run.member_actions(own)
    changed = np.abs(after - before).reshape(len(own), -1).max(1) > 0
    assert np.array_equal(changed, run.owner == 1)


def test_mmd_switch():
    """mmd off: the loss term is zero and the GA mutates every non-elite row (no rows for gradient steps); mmd on:
    the term is beta MMD^2 > 0 for actions unlike the elite's, and the bottom half is kept for eq. 10."""
    gen = torch.Generator().manual_seed(0)
    actions = torch.rand(3, 16, 2, generator=gen) * 2 - 1
    elite = torch.rand(1, 16, 2, generator=gen) * 2 - 1
    off, on = EvoConfig(mmd=False), EvoConfig(mmd=True)
    assert torch.equal(mmd_term(actions, elite, off), torch.zeros(3))
    assert (mmd_term(actions, elite, on) > 0).all()
    assert torch.allclose(mmd_term(elite.expand(3, -1, -1), elite, on), torch.zeros(3), atol=1e-6)
    run_off = GMTD3(_cfg(population_size=4, mmd=False))
    _, rows_off = run_off.ga_step(np.arange(4.0))
    assert len(rows_off) == 0
    assert np.isnan(run_off.mmd_train(rows_off))
    run_on = GMTD3(_cfg(population_size=4, mmd=True))
    _, rows_on = run_on.ga_step(np.arange(4.0))
    assert list(rows_on) == [2, 3]


def test_mmd_training_moves_only_its_rows():
    run = GMTD3(_cfg(population_size=4))
    run.generation()                       # fills the replay
    before = run.pop.clone()
    run.mmd_train(np.array([2, 3]))
    assert torch.equal(run.pop[:2], before[:2])
    assert not torch.equal(run.pop[2:], before[2:])


@pytest.mark.parametrize("stable", [True, False])
def test_stable_mutation_switch(monkeypatch, stable):
    """stable_mutation on: the sensitivity-scaled step on genetic-memory states; off: the plain Gaussian step."""
    calls = {"sensitivity": 0, "gaussian": 0}
    real_sens, real_gauss = evolution.sensitivity, evolution.gaussian_mutate

    def sens(*a, **k):
        calls["sensitivity"] += 1
        return real_sens(*a, **k)

    def gauss(*a, **k):
        calls["gaussian"] += 1
        return real_gauss(*a, **k)

    monkeypatch.setattr(evolution, "sensitivity", sens)
    monkeypatch.setattr(evolution, "gaussian_mutate", gauss)
    run = GMTD3(_cfg(population_size=4, mmd=False, stable_mutation=stable))
    run.generation()
    assert calls == ({"sensitivity": 1, "gaussian": 0} if stable else {"sensitivity": 0, "gaussian": 1})
    # genetic memory: filled from the members' own worlds only with the stable mutation on
    assert (run.memory.size > 0).all() == stable


def test_population_zero_is_the_fast_td3_update_path():
    """population_size 0: one generation is Run.collect + Run.learn, step for step: the same weights as FastTD3's
    own run of the same config and seed."""
    cfg = _cfg(population_size=0, generation_steps=40)
    assert cfg.algo == "td3"
    gm = GMTD3(cfg, SHORT)
    gm.generation()
    ref = Run(cfg.fast, SHORT)
    for _ in range(40):
        ref.collect()
        ref.learn()
    assert gm.learner.n_updates == ref.learner.n_updates > 0
    for name, module in (("actor", "actor"), ("critic", "critic")):
        a, b = getattr(gm.learner, module).state_dict(), getattr(ref.learner, module).state_dict()
        assert all(torch.equal(a[k], b[k]) for k in a), name
    assert gm.env_steps == ref.env_steps == 40


def test_algo_names_and_toml(tmp_path):
    assert _cfg(mmd=False, stable_mutation=False).algo == "ga-td3"
    assert _cfg().algo == "gm-td3"
    assert _cfg(mmd=False).algo == "gm-td3-no-mmd"
    assert _cfg(stable_mutation=False).algo == "gm-td3-no-stable-mutation"
    path = tmp_path / "c.toml"
    path.write_text("[gm]\nenv_steps = 99\n[fast]\nn_worlds = 32\ncritic_hidden = [64, 64]\n"
                    "[evo]\npopulation_size = 2\nmmd = false\n")
    cfg = GMTD3Config.load(path)
    assert cfg.env_steps == 99 and cfg.fast.n_worlds == 32 and cfg.fast.critic_hidden == (64, 64)
    assert cfg.population_size == 2 and not cfg.evo.mmd and cfg.evo.stable_mutation


def test_shipped_config_loads():
    from pathlib import Path
    path = Path(__file__).resolve().parents[2] / "policies" / "pretrained" / "gm_td3_scratch.toml"
    cfg = GMTD3Config.load(path)
    assert cfg.algo == "gm-td3" and cfg.population_size > 0


def test_shipped_checkpoint_records_how_it_was_made():
    """policies/pretrained/gm_td3_scratch.pt: a plain Actor checkpoint from a random start, made by the committed
    config with its budget and seed."""
    from pathlib import Path
    root = Path(__file__).resolve().parents[2] / "policies" / "pretrained"
    payload = ckpt.load(root / "gm_td3_scratch.pt", kind="actor")
    meta = payload["meta"]
    cfg = GMTD3Config.load(root / "gm_td3_scratch.toml")
    assert meta["algo"] == cfg.algo == "gm-td3" and meta["trainer"] == "policies.gm_td3"
    assert meta["config_path"] == "policies/pretrained/gm_td3_scratch.toml"
    assert meta["seed"] == cfg.fast.seed and meta["budget_env_steps"] == meta["env_steps"] == cfg.env_steps
    assert meta["stopped_by"] == "env_steps" and meta["init"].startswith("random")
    assert meta["config"]["fast"]["bf16"] is cfg.fast.bf16 is False
    assert meta["config"]["evo"] == dataclasses.asdict(cfg.evo)
    assert payload["residual_scale"] == 0.0
    ckpt.load_actor_policy(root / "gm_td3_scratch.pt", ScenarioConfig())

"""The IPPO baseline (`policies.ppo`): GAE and the clipped surrogate on hand values, a tiny run reproduced bit for
bit, its checkpoint flown by `sim.evaluate`, and `swarm train --config` dispatching a [ppo] config to it."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import torch

from policies import checkpoint as ckpt
from policies import scripted
from policies.ppo import PPOConfig, clipped_surrogate, gae, gaussian_log_prob, train
from sim.config import ScenarioConfig
from sim.evaluate import evaluate


def test_gae_on_a_hand_computed_sequence():
    # One stream, gamma 0.5, lambda 0.5 (gamma lambda = 0.25):
    #   t=0  r=1  V=2  next V=3 (t=1)            delta0 = 1 + 0.5*3 - 2 = 0.5
    #   t=1  r=2  V=3  terminated (capture)      delta1 = 2 + 0 - 3 = -1          (no bootstrap)
    #   t=2  r=0  V=1  next V=4 (t=3)            delta2 = 0 + 0.5*4 - 1 = 1
    #   t=3  r=1  V=4  truncated, V(final) = 6   delta3 = 1 + 0.5*6 - 4 = 0       (bootstrapped)
    #   t=4  r=3  V=2  rollout ends, V(next)=2   delta4 = 3 + 0.5*2 - 2 = 2
    # A4 = 2; A3 = 0 (episode ended: nothing carries over); A2 = 1 + 0.25*0 = 1; A1 = -1; A0 = 0.5 + 0.25*(-1) = 0.25
    r = np.array([1.0, 2.0, 0.0, 1.0, 3.0])[:, None]
    v = np.array([2.0, 3.0, 1.0, 4.0, 2.0])[:, None]
    nv = np.array([3.0, 99.0, 4.0, 6.0, 2.0])[:, None]        # 99: never used (terminal)
    term = np.array([False, True, False, False, False])[:, None]
    ended = np.array([False, True, False, True, False])[:, None]
    adv, ret = gae(r, v, nv, term, ended, gamma=0.5, lam=0.5)
    np.testing.assert_allclose(adv[:, 0], [0.25, -1.0, 1.0, 0.0, 2.0])
    np.testing.assert_allclose(ret[:, 0], [2.25, 2.0, 2.0, 4.0, 4.0])


def test_gae_streams_are_independent_and_lambda_one_is_monte_carlo():
    r = np.array([[1.0, 5.0], [1.0, 5.0], [1.0, 5.0]])
    v = np.zeros((3, 2))
    nv = np.zeros((3, 2))
    term = np.array([[False, False], [False, False], [True, False]])
    ended = term.copy()
    adv, _ = gae(r, v, nv, term, ended, gamma=0.9, lam=1.0)
    np.testing.assert_allclose(adv[:, 0], [1 + 0.9 + 0.81, 1 + 0.9, 1.0])
    np.testing.assert_allclose(adv[:, 1], [5 + 4.5 + 4.05, 5 + 4.5, 5.0])


def test_clipped_surrogate_on_hand_values():
    # eps 0.2: ratio 1.5, A = +1 -> min(1.5, 1.2) = 1.2; ratio 0.5, A = +1 -> min(0.5, 0.8) = 0.5;
    #          ratio 1.5, A = -1 -> min(-1.5, -1.2) = -1.5; ratio 0.5, A = -1 -> min(-0.5, -0.8) = -0.8
    # loss = -mean(1.2, 0.5, -1.5, -0.8) = -(-0.6) / 4 = 0.15
    ratio = torch.tensor([1.5, 0.5, 1.5, 0.5])
    adv = torch.tensor([1.0, 1.0, -1.0, -1.0])
    assert float(clipped_surrogate(ratio, adv, 0.2)) == pytest.approx(0.15)
    # no gradient through the clipped branch where it binds: d/dratio of -1.2 is 0
    ratio.requires_grad_(True)
    clipped_surrogate(ratio, adv, 0.2).backward()
    np.testing.assert_allclose(ratio.grad.numpy(), [0.0, -0.25, 0.25, 0.0])


def test_gaussian_log_prob_matches_torch():
    x, mu, log_std = torch.tensor([[0.3, -1.2]]), torch.tensor([[0.1, 0.4]]), torch.tensor([-0.5, 0.2])
    want = torch.distributions.Normal(mu, log_std.exp()).log_prob(x).sum(-1)
    torch.testing.assert_close(gaussian_log_prob(x, mu, log_std), want)


TINY = PPOConfig(seed=3, env_steps=60, n_worlds=4, rollout_steps=30, minibatch_size=64, epochs=2,
                 value_hidden=(16,), final_eval_episodes=2)
SHORT = ScenarioConfig(time_limit_s=10.0)           # 20 steps: episodes end (time limit) inside a rollout


def test_tiny_run_reproduces_and_its_checkpoint_flies(tmp_path):
    recs, payloads = [], []
    for name in ("a", "b"):
        recs.append(train(TINY, tmp_path / name, log=lambda s: None, scenario=SHORT))
        payloads.append(ckpt.load(tmp_path / name / "pursuer.pt", kind="actor"))
    a, b = (p["actor"] for p in payloads)
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert recs[0]["losses/value"] == recs[1]["losses/value"]
    assert recs[0]["train/episodes"] > 0 and 0.0 <= recs[0]["train/capture_rate"] <= 1.0
    assert all(np.isfinite(recs[0][k]) for k in ("losses/policy", "losses/value", "losses/entropy"))
    meta = payloads[0]["meta"]
    assert meta["algo"] == "ippo" and meta["seed"] == 3 and meta["env_steps"] == 60
    assert meta["config"]["n_worlds"] == 4 and meta["stopped_by"] == "env_steps" and meta["wall_s"] > 0
    lines = (tmp_path / "a" / "metrics.jsonl").read_text().splitlines()
    assert len(lines) == 3            # two iterations and the final evaluation
    assert "NaN" not in "".join(lines)  # strict JSON: an iteration with no finished episode records null
    policy = ckpt.load_actor_policy(tmp_path / "a" / "pursuer.pt", SHORT)
    report = evaluate(SHORT, policy, scripted.evader, episodes=2, seed=1000)
    assert report.episodes == 2
    # another seed gives other weights
    train(PPOConfig(**{**TINY.to_dict(), "seed": 4}), tmp_path / "c", log=lambda s: None, scenario=SHORT)
    c = ckpt.load(tmp_path / "c" / "pursuer.pt", kind="actor")["actor"]
    assert not all(torch.equal(a[k], c[k]) for k in a)


def test_config_loader_refuses_unknown_keys(tmp_path):
    (tmp_path / "bad.toml").write_text("[ppo]\nlearning_rate = 1e-3\n")
    with pytest.raises(ValueError, match="unknown key"):
        PPOConfig.load(tmp_path / "bad.toml")
    (tmp_path / "ok.toml").write_text("[ppo]\nlr = 1\nvalue_hidden = [8, 8]\n")
    cfg = PPOConfig.load(tmp_path / "ok.toml")
    assert cfg.lr == 1.0 and isinstance(cfg.lr, float) and cfg.value_hidden == (8, 8)


TINY_TOML = """
[ppo]
seed = 5
env_steps = 20
n_worlds = 3
rollout_steps = 10
minibatch_size = 32
epochs = 1
value_hidden = [8]
final_eval_episodes = 0
"""


def _swarm(*args):
    return subprocess.run([sys.executable, "-m", "swarm", *args], capture_output=True, text=True, timeout=300)


def test_swarm_train_dispatches_a_ppo_config(tmp_path):
    (tmp_path / "tiny.toml").write_text(TINY_TOML)
    (tmp_path / "short.toml").write_text("time_limit_s = 5.0\n")
    proc = _swarm("train", "--config", str(tmp_path / "tiny.toml"), "--scenario", str(tmp_path / "short.toml"),
                  "--out", str(tmp_path / "run"))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "IPPO" in proc.stdout and "pursuer.pt" in proc.stdout
    payload = ckpt.load(tmp_path / "run" / "pursuer.pt", kind="actor")
    assert payload["meta"]["trainer"] == "policies.ppo" and payload["meta"]["budget_env_steps"] == 20
    refused = _swarm("train", "--config", str(tmp_path / "tiny.toml"), "--episodes", "10",
                     "--out", str(tmp_path / "x"))
    assert refused.returncode == 2 and "--episodes" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1 and not (tmp_path / "x").exists()


def test_the_committed_config_loads_and_dispatches():
    from pathlib import Path

    from swarm.commands.train import is_ppo_config, is_scratch_config

    path = Path(__file__).resolve().parents[2] / "policies" / "pretrained" / "ippo.toml"
    cfg = PPOConfig.load(path)
    assert cfg.seed == 0 and cfg.iterations * cfg.rollout_steps == cfg.env_steps
    assert is_ppo_config(path) and not is_scratch_config(path)


def test_attacker_share_flies_the_attackers_in_its_worlds_and_redraws_them_at_resets(tmp_path):
    """With attacker_share each world's enemy is its kind's (the attacker's action, not the scripted one), kinds are
    redrawn when a world's episode ends, and the run still reproduces bit for bit."""
    from policies.enemies import ATTACKERS
    from policies.ppo import Run
    from policies.training_enemies import PLANNING, SCRIPTED
    cfg = PPOConfig(**{**TINY.to_dict(), "attacker_share": 1.0, "n_worlds": 6})
    run = Run(cfg, SHORT)
    assert set(run.enemy_kind) <= {2, 3} and len(set(run.enemy_kind)) == 2    # planning and feinting, no scripted
    flown = run._enemy_actions()
    world = run.env.world.read_only()
    planning = run.enemy_kind == PLANNING
    alone = ATTACKERS["planning"]()(world.index(np.flatnonzero(planning)).read_only(), run.env.cfg)[:, -1]
    assert np.array_equal(flown[planning], alone)
    assert not np.allclose(flown, scripted.evader(world, run.env.cfg)[:, -1])
    assert Run(PPOConfig(**TINY.to_dict()), SHORT).enemy_kind is None              # share 0: the scripted enemy only
    before = run.rng_enemy.bit_generator.state["state"]["state"]
    run.rollout()                         # 30 steps of 20-step episodes: every world resets once
    assert run.rng_enemy.bit_generator.state["state"]["state"] != before and run.episodes >= cfg.n_worlds
    draws = []
    for name in ("a", "b"):
        train(cfg, tmp_path / name, log=lambda s: None, scenario=SHORT)
        draws.append(ckpt.load(tmp_path / name / "pursuer.pt", kind="actor"))
    assert all(torch.equal(draws[0]["actor"][k], draws[1]["actor"][k]) for k in draws[0]["actor"])
    assert "attackers in 1" in draws[0]["meta"]["enemy"]
    with pytest.raises(ValueError, match="attacker_share"):
        PPOConfig(attacker_share=1.5)
    assert SCRIPTED not in run.enemy_kind

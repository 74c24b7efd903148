"""`swarm train --config` with a from-scratch GM-TD3 config ([gm] / [fast] tables) runs `policies.gm_td3`: the same
config and seed give the same actor; flags that belong to the other trainer are refused in one line."""

from __future__ import annotations

import subprocess
import sys

import torch

from policies import checkpoint as ckpt

TINY = """
[gm]
env_steps = 40
generation_steps = 20
validation_episodes = 2
inject_every = 1
[fast]
seed = 5
n_worlds = 8
batch_size = 32
actor_batch_size = 32
learning_starts = 50
replay_capacity = 5000
eval_episodes = 2
critic_hidden = [16, 16]
n_step = 3
[evo]
population_size = 2
memory_capacity = 32
sensitivity_samples = 8
mmd_steps = 1
mmd_batch_size = 16
"""
SHORT = "time_limit_s = 10.0\n"


def _swarm(*args):
    return subprocess.run([sys.executable, "-m", "swarm", *args], capture_output=True, text=True, timeout=300)


def test_scratch_config_trains_and_reproduces(tmp_path):
    (tmp_path / "tiny.toml").write_text(TINY)
    (tmp_path / "short.toml").write_text(SHORT)
    outs = []
    for name in ("a", "b"):
        proc = _swarm("train", "--config", str(tmp_path / "tiny.toml"), "--scenario", str(tmp_path / "short.toml"),
                      "--out", str(tmp_path / name))
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert "from a random start" in proc.stdout and "pursuer.pt" in proc.stdout
        outs.append(ckpt.load(tmp_path / name / "pursuer.pt", kind="actor"))
    a, b = (o["actor"] for o in outs)
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert outs[0]["meta"]["seed"] == 5 and outs[0]["meta"]["budget_env_steps"] == 40


def test_flags_of_the_other_trainer_are_refused(tmp_path):
    (tmp_path / "tiny.toml").write_text(TINY)
    proc = _swarm("train", "--config", str(tmp_path / "tiny.toml"), "--episodes", "10", "--resume",
                  "--out", str(tmp_path / "x"))
    assert proc.returncode == 2
    assert "--episodes, --resume" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()

"""A training process killed with SIGKILL resumes from its last checkpoint and ends where an uninterrupted run of
the same seed ends: same metrics per generation, same champion weights."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import torch

from policies import checkpoint as ckpt
from tests.policies.test_train import TINY_TOML

# the tiny training config of the policies tests, run longer and checkpointed every generation
CONFIG = TINY_TOML.replace("episodes = 6\n", "episodes = 60\ncheckpoint_every = 1\n", 1)
assert CONFIG != TINY_TOML


def _train(cfg: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "swarm", "train", "--config", str(cfg), "--out", str(out), "--evader", "td3",
            "--seed", "3", "--no-progress", *extra]


def _metrics(run: Path) -> list[dict]:
    lines = (run / "metrics.jsonl").read_text().splitlines()
    strip = lambda m: {k: v for k, v in m.items() if not k.startswith("time/") and "per_s" not in k}
    return [strip(json.loads(line)) for line in lines]


def test_sigkilled_training_resumes_to_the_uninterrupted_result(tmp_path):
    cfg = tmp_path / "train.toml"
    cfg.write_text(CONFIG)
    full = subprocess.run(_train(cfg, tmp_path / "full"), capture_output=True, text=True, timeout=300)
    assert full.returncode == 0, full.stderr
    generations = len(_metrics(tmp_path / "full"))
    assert generations >= 10

    part = tmp_path / "part"
    proc = subprocess.Popen(_train(cfg, part), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        done = (part / "metrics.jsonl").read_text().count("\n") if (part / "metrics.jsonl").exists() else 0
        if done >= 3 and (part / "state.pt").exists():
            break
        time.sleep(0.02)
    assert proc.poll() is None, "training ended before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(10)
    killed_at = len(_metrics(part))
    assert 3 <= killed_at < generations

    resumed = subprocess.run(_train(cfg, part, "--resume"), capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert _metrics(part) == _metrics(tmp_path / "full")
    a = ckpt.load(tmp_path / "full" / "pursuer.pt")["actor"]
    b = ckpt.load(part / "pursuer.pt")["actor"]
    assert list(a) == list(b) and len(a) >= 8
    assert all(torch.equal(a[name], b[name]) for name in a)

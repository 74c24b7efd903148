"""Rollouts and evaluation on a local Ray cluster (2 CPUs): the same run with 1 and 2 workers and without Ray; a
worker killed mid-generation is replaced and the generation is not lost; `swarm eval --ray` prints the same
figures as without Ray."""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
import torch

ray = pytest.importorskip("ray")

from policies.distributed import RayPool  # noqa: E402
from policies.train import train  # noqa: E402
from sim.config import ScenarioConfig  # noqa: E402
from sim.evaluate import run_episodes  # noqa: E402
from policies import scripted  # noqa: E402
from tests.policies.test_train import tiny  # noqa: E402

ROOT = Path(__file__).parents[2]
# 4 individuals x 2 worlds + 2 TD3 worlds + 1 demonstration = 11 worlds a generation, 2 generations
CONFIG = dict(algo="gm-td3", evader="td3", episodes=22, worlds_per_individual=2, td3_worlds=2, demo_worlds=1,
              evo={"population_size": 4, "memory_capacity": 64, "sensitivity_samples": 16, "mmd_steps": 2,
                   "mmd_batch_size": 16})


@pytest.fixture(scope="module")
def cluster():
    """A local cluster of 2 CPUs, its files (sockets, logs) in a temp folder, its auth token in the environment,
    no usage statistics; its address (subprocesses join it as drivers)."""
    temp = tempfile.mkdtemp(prefix="ray-", dir="/tmp")       # short: Ray's socket paths have a length limit
    env = {"RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_TOKEN": secrets.token_hex(32)}   # no ~/.ray/auth_token
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        ray.init(num_cpus=2, include_dashboard=False, _temp_dir=temp, logging_level="WARNING",
                 configure_logging=False, log_to_driver=False)
        yield ray.get_runtime_context().gcs_address
    finally:
        ray.shutdown()
        for k, v in saved.items():
            os.environ.pop(k) if v is None else os.environ.__setitem__(k, v)
        shutil.rmtree(temp, ignore_errors=True)


def _metrics(run: Path) -> list[dict]:
    keep = lambda k: not k.startswith(("time/", "workers/")) and "per_s" not in k
    return [{k: v for k, v in json.loads(line).items() if keep(k)}
            for line in (run / "metrics.jsonl").read_text().splitlines()]


def _same_run(a, b, run_a: Path, run_b: Path) -> None:
    assert _metrics(run_a) == _metrics(run_b)
    assert torch.equal(a.pop, b.pop)
    n = len(a.replay)
    assert n == len(b.replay) and np.array_equal(a.replay.obs[:n], b.replay.obs[:n])
    for x, y in zip(a.pursuer.critic.parameters(), b.pursuer.critic.parameters()):
        assert torch.equal(x, y)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("inprocess")
    return train(tiny(**CONFIG), out, log=lambda s: None), out


def _train_on(pool: RayPool, reference, out) -> list[dict]:
    """Train the tiny run on `pool` into `out`, check it equals the in-process run, return its metrics."""
    try:
        run = train(tiny(**CONFIG), out, log=lambda s: None, pool=pool)
    finally:
        pool.close()
    _same_run(reference[0], run, reference[1], out)
    return [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]


@pytest.mark.parametrize("workers", [1, 2])
def test_same_seed_same_run_with_any_number_of_workers(cluster, reference, tmp_path, workers):
    lines = _train_on(RayPool.start(workers=workers, log=lambda s: None), reference, tmp_path)
    assert {m["workers/n"] for m in lines} == {workers} and all(m["workers/replaced"] == 0 for m in lines)


def test_a_worker_killed_mid_generation_is_replaced_and_its_work_redone(cluster, reference, tmp_path):
    messages = []
    pool = RayPool.start(workers=2, log=messages.append)

    def kill_one(p: RayPool) -> None:      # the first generation's work is out: worker 0's process dies
        p.after_submit = None
        os.kill(p.pids[0], signal.SIGKILL)

    pool.after_submit = kill_one
    lines = _train_on(pool, reference, tmp_path)
    assert [m["workers/replaced"] for m in lines] == [1, 0]
    assert len(messages) == 1 and "worker 0" in messages[0] and "generation 1" in messages[0]
    assert "replaced" in messages[0]


def test_swarm_train_ray_joins_a_cluster_and_trains(cluster, tmp_path):
    from tests.policies.test_train import TINY_TOML

    conf = tmp_path / "tiny.toml"
    conf.write_text(TINY_TOML)
    cmd = [sys.executable, "-m", "swarm", "train", "--config", str(conf), "--out", str(tmp_path / "run"),
           "--evader", "scripted", "--seed", "3", "--no-progress", "--ray", cluster, "--workers", "2"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=240, cwd=ROOT, env=os.environ.copy())
    assert res.returncode == 0, res.stderr
    assert "ray: 2 workers" in res.stderr
    lines = [json.loads(x) for x in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert lines and all(m["workers/n"] == 2 for m in lines)


def test_evaluation_on_workers_equals_one_process(cluster):
    cfg = ScenarioConfig().replace(time_limit_s=60.0)
    pool = RayPool.start(workers=2, log=lambda s: None)
    try:
        spread = pool.run_episodes(cfg, scripted.pursuers, scripted.evader, 30, 7, batch_size=8)
    finally:
        pool.close()
    whole = run_episodes(cfg, scripted.pursuers, scripted.evader, 30, 7, batch_size=8)
    assert sorted(spread) == sorted(whole)
    for k in whole:
        assert np.array_equal(spread[k], whole[k]), k


def _eval(*extra: str) -> dict:
    cmd = [sys.executable, "-m", "swarm", "eval", "--pursuers", "scripted", "--episodes", "24", "--seed", "5",
           "--batch", "6", "--json", "--no-log", *extra]
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=240, cwd=ROOT, env=env)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def test_swarm_eval_ray_prints_the_figures_of_a_run_without_ray(cluster):
    assert _eval("--ray", cluster, "--workers", "2") == _eval()


def test_ray_flag_without_ray_installed_says_how_to_install(tmp_path):
    fake = tmp_path / "ray"
    fake.mkdir()
    (fake / "__init__.py").write_text("raise ImportError('no ray here')\n")
    env = {**os.environ, "PYTHONPATH": f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    cmd = [sys.executable, "-m", "swarm", "eval", "--pursuers", "scripted", "--episodes", "2", "--no-log", "--ray"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=ROOT, env=env)
    assert res.returncode == 2
    assert res.stderr.strip().splitlines()[-1].endswith('pip install ".[ray]"')

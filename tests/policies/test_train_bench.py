"""`swarm bench train` on a tiny setting: the JSON holds the three figures, positive and consistent."""

import argparse
import json

import pytest
import torch


@pytest.fixture(autouse=True)
def _one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def test_bench_train_json_figures(capsys):
    from swarm.bench.train import TARGET_LEARNER_SAMPLES_PER_S, TARGET_ROLLOUT_WORLD_STEPS_PER_S, run_bench_train

    args = argparse.Namespace(worlds=8, batch_size=64, seconds=0.6, rounds=2, bf16=None, threads=1, seed=0,
                              json=True)
    figures = run_bench_train(args)
    printed = json.loads(capsys.readouterr().out)
    assert printed["learner_samples_per_s"] == pytest.approx(figures["learner_samples_per_s"])
    assert figures["worlds"] == 8 and figures["batch_size"] == 64 and figures["rounds"] == 2
    for key in ("world_steps_per_s", "rollout_world_steps_per_s", "learner_updates_per_s", "learner_samples_per_s",
                "training_world_steps_per_s"):
        assert figures[key] > 0, key
    # samples = batch x updates; ratios are to the world's own rate of the same run
    assert figures["learner_samples_per_s"] == pytest.approx(64 * figures["learner_updates_per_s"])
    assert figures["ratio_rollout_to_world"] == pytest.approx(
        figures["rollout_world_steps_per_s"] / figures["world_steps_per_s"])
    assert figures["ratio_learner_samples_to_world"] == pytest.approx(
        figures["learner_samples_per_s"] / figures["world_steps_per_s"])
    assert len(figures["rates"]["world"]) == 2
    # a training step is a collect and its updates: slower than either alone
    assert figures["training_world_steps_per_s"] < figures["rollout_world_steps_per_s"]
    assert sum(figures["rollout_part_share"].values()) <= 1.0 + 1e-9
    assert figures["target_rollout_world_steps_per_s"] == TARGET_ROLLOUT_WORLD_STEPS_PER_S == 50_000
    assert figures["target_learner_samples_per_s"] == TARGET_LEARNER_SAMPLES_PER_S == 100_000
    assert figures["rollout_target_met"] == (figures["rollout_world_steps_per_s"] >= 50_000)
    assert figures["learner_target_met"] == (figures["learner_samples_per_s"] >= 100_000)


def test_bench_train_is_a_bench_target():
    from swarm.cli import build_parser

    args = build_parser().parse_args(["bench", "train", "--worlds", "16", "--batch-size", "128", "--json"])
    assert args.target == "train" and args.worlds == 16 and args.batch_size == 128 and args.json

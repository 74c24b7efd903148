"""A tiny `swarm experiment paper` writes its plots and table."""

from policies.experiment import ExperimentConfig, run_experiment
from tests.policies.test_train import TINY


def test_tiny_experiment_writes_plots_and_table(tmp_path):
    train = {k: v for k, v in TINY.items() if k != "episodes"}
    exp = ExperimentConfig(seeds=(0,), episodes=4, eval_episodes=3, speed_ratios=(1.4, 4.0), train=train,
                           out_dir=str(tmp_path / "docs"), runs_dir=str(tmp_path / "runs"))
    path = run_experiment(exp, log=lambda s: None)
    text = path.read_text()
    assert "| gm-td3 |" in text and "| scripted baseline |" in text and "(n=3)" in text
    assert (tmp_path / "docs" / "fig19_success_vs_episodes.png").stat().st_size > 1000
    assert (tmp_path / "docs" / "fig20_success_vs_speed_ratio.png").stat().st_size > 1000
    # A second run reuses the trained runs.
    messages = []
    run_experiment(exp, log=messages.append)
    assert any("reusing" in m for m in messages)


def test_a_residual_experiment_on_the_hunting_base_reports_both_baselines(tmp_path):
    train = {k: v for k, v in TINY.items() if k != "episodes"}
    train.update(residual_scale=0.1, residual_base="hunting", init_actor="zero")
    exp = ExperimentConfig(seeds=(0,), episodes=3, eval_episodes=2, speed_ratios=(2.0,), algos=("td3",),
                           train=train, out_dir=str(tmp_path / "docs"), runs_dir=str(tmp_path / "runs"))
    text = run_experiment(exp, log=lambda s: None).read_text()
    assert "| td3 |" in text and "| scripted baseline |" in text and "| hunting baseline |" in text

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


def test_an_experiment_evaluates_against_each_enemy_listed_and_pairs_the_algorithms(tmp_path):
    train = {k: v for k, v in TINY.items() if k != "episodes"}
    train["more_evaders"] = ["policies/pretrained/cotrained_evader.pt+safety"]   # needs the frozen `evader` below
    enemies = ("scripted", "policies/pretrained/cotrained_evader.pt+safety")
    exp = ExperimentConfig(seeds=(0, 1), episodes=3, eval_episodes=3, speed_ratios=(1.4, 4.0),
                           algos=("td3", "gm-td3"), evader="policies/pretrained/cotrained_safe_evader.pt",
                           eval_evaders=enemies, train=train,
                           out_dir=str(tmp_path / "docs"), runs_dir=str(tmp_path / "runs"))
    messages = []
    text = run_experiment(exp, log=messages.append).read_text()
    assert "## Against scripted" in text and "## Against cotrained_evader+safety" in text
    assert "cotrained_safe_evader.pt and policies/pretrained/cotrained_evader.pt+safety (taking turns" in text
    tables = text.split("## Against ")[1:]
    assert len(tables) == 2
    for table in tables:
        assert "| td3 |" in table and "| gm-td3 |" in table and "| scripted baseline |" in table
        assert table.count("(n=6)") == 3 * 2 * 2        # 3 policies x 2 ratios x (capture, defended), 2 seeds
        paired = [line for line in table.splitlines() if line.startswith("| only td3 / only gm-td3")]
        assert len(paired) == 1 and paired[0].count("(p = ") == 2
    # every run flew against each enemy (2 algos x 2 seeds x 2 enemies x 2 ratios)
    assert sum(" vs cotrained_evader+safety ratio" in m for m in messages if m.startswith("  td3")
               or m.startswith("  gm-td3")) == 2 * 2 * 2
    import json
    cfg = json.loads((tmp_path / "runs" / "td3-s0" / "config.json").read_text())
    assert cfg["evader"] == "policies/pretrained/cotrained_safe_evader.pt"     # trained against the frozen enemy


def test_experiment_cli_trains_against_the_configs_enemy_and_refuses_a_bad_evaluation_enemy(tmp_path):
    import argparse
    from swarm.commands.experiment import build_config, register
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    three = "policies/pretrained/residual_hunting_three_enemies.toml"
    exp = build_config(parser.parse_args(["experiment", "paper", "--config", three]))
    assert exp.evader == "policies/pretrained/cotrained_safe_evader.pt"
    assert exp.train["more_evaders"] == ["policies/pretrained/cotrained_evader.pt+safety"]
    exp = build_config(parser.parse_args(["experiment", "paper", "--config", three, "--evader", "scripted"]))
    assert exp.evader == "scripted"
    from tests.test_cli import swarm
    proc = swarm("experiment", "paper", "--reduced", "--eval-evaders", "nowhere/enemy.pt",
                 "--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "docs"), check=False)
    assert proc.returncode != 0 and "nowhere/enemy.pt" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "runs").exists()            # refused before any training


def test_an_experiment_writes_under_runs_unless_told_otherwise():
    assert ExperimentConfig().out_dir.startswith("runs/") and ExperimentConfig.reduced().out_dir.startswith("runs/")


def test_the_page_names_every_training_enemy():
    from policies.experiment import _trained_against
    assert _trained_against(ExperimentConfig(train={})) == "scripted"
    exp = ExperimentConfig(train={"attacker_share": 0.5})
    assert _trained_against(exp) == "scripted, the planning and feinting attackers in 50%"
    exp = ExperimentConfig(evader="a.pt", train={"more_evaders": ["b.pt"], "scripted_evader_share": 0.25})
    assert _trained_against(exp) == "a.pt and b.pt (taking turns over the worlds), the scripted enemy in 25% of the worlds"

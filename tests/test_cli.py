"""A tiny end-to-end run of each front-door command, through the real console entry point."""

import json
import subprocess
import sys

import pytest

from swarm.bench.sim import run_bench_sim


def swarm(*args, cwd=None, check=True):
    proc = subprocess.run([sys.executable, "-m", "swarm", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=300)
    if check and proc.returncode != 0:
        raise AssertionError(f"swarm {' '.join(args)} exited {proc.returncode}:\n{proc.stdout}\n{proc.stderr}")
    return proc


def test_help_lists_the_commands():
    out = swarm("--help").stdout
    for name in ("demo", "eval", "bench", "train", "replay", "view"):
        assert name in out


def test_eval_json_reports_rates_with_intervals():
    body = json.loads(swarm("eval", "--pursuers", "scripted", "--episodes", "6", "--batch", "3", "--json", "--no-log",
                            "--n-pursuers", "4").stdout)
    assert body["episodes"] == 6
    assert set(body["by_team_size"]) == {"4"}
    lo, hi = body["success"]["ci95"]
    assert 0.0 <= lo <= body["success"]["rate"] <= hi <= 1.0
    total = sum(body[k]["count"] for k in ("success", "breach", "timeout", "evader_lost"))
    assert total == 6


def test_eval_paired_with_a_baseline_counts_the_same_episodes():
    body = json.loads(swarm("eval", "--pursuers", "scripted", "--paired-with", "policies.scripted:evader",
                            "--episodes", "6", "--json", "--no-log").stdout)
    paired = body["paired"]                  # policies.scripted:evader leaves the pursuers' actions at zero
    assert paired["baseline"] == "policies.scripted:evader"
    assert paired["both"] + paired["only_pursuers"] == body["success"]["count"]
    assert paired["both"] + paired["only_baseline"] == paired["baseline_success"]["count"]
    assert sum(paired[k] for k in ("both", "only_pursuers", "only_baseline", "neither")) == 6
    assert 0.0 < paired["mcnemar_p"] <= 1.0
    same = json.loads(swarm("eval", "--pursuers", "scripted", "--paired-with", "scripted", "--episodes", "3",
                            "--json", "--no-log").stdout)["paired"]
    assert same["only_pursuers"] == same["only_baseline"] == 0 and same["mcnemar_p"] == 1.0


def test_eval_flies_an_enemy_checkpoint_through_its_safety_layer():
    from policies.loader import PRETRAINED_DIR

    spec = f"{PRETRAINED_DIR / 'cotrained_evader.pt'}+safety"
    body = json.loads(swarm("eval", "--pursuers", "scripted", "--evader", spec, "--episodes", "4", "--json",
                            "--no-log").stdout)
    assert body["evader"] == spec and body["episodes"] == 4


def test_eval_is_the_same_whatever_the_batch_size():
    a = json.loads(swarm("eval", "--pursuers", "scripted", "--episodes", "4", "--batch", "4", "--json", "--no-log").stdout)
    b = json.loads(swarm("eval", "--pursuers", "scripted", "--episodes", "4", "--batch", "1", "--json", "--no-log").stdout)
    assert a["success"] == b["success"] and a["breach"] == b["breach"]


@pytest.mark.parametrize("args, message", [
    (("eval", "--pursuers", "nothing-here"), "neither"),
    (("eval", "--pursuers", "missing.pt"), "does not exist"),
    (("eval", "--pursuers", "os:no_such_function"), "no callable"),
    (("eval", "--speed-ratio", "-2"), "speed_ratio"),
    (("eval", "--scenario", "/nonexistent.toml"), "cannot read"),
    (("eval", "--pursuers", "scripted+safety"), "enemy's safety layer"),
    (("eval", "--evader", "missing.pt+safety"), "does not exist"),
])
def test_user_errors_are_clear_and_have_no_traceback(args, message):
    proc = swarm(*args, check=False)
    assert proc.returncode == 2
    assert message in proc.stderr and "Traceback" not in proc.stderr


def test_demo_writes_outcome_picture_and_log(tmp_path):
    proc = swarm("demo", "--pursuers", "scripted", "--out", str(tmp_path / "run"), "--seed", "3")
    assert "outcome:" in proc.stdout
    assert (tmp_path / "run" / "demo.png").stat().st_size > 10_000
    assert (tmp_path / "run" / "run.mcap").stat().st_size > 1_000


def test_bench_sim_measures_against_the_reference(capsys):
    result = run_bench_sim(min_time_s=0.05, batch_sizes=(1, 64))
    rows = {(r["env"], r["batch"]): r for r in result["rows"]}
    assert set(rows) == {("batched", 1), ("batched", 64), ("pettingzoo", 1)}
    for r in rows.values():
        assert r["env_steps_per_s"] > 0 and 0 < r["ratio_to_kinematics"] < 1
        assert r["agent_steps_per_s"] == pytest.approx(7 * r["env_steps_per_s"])
    assert "ratio" in capsys.readouterr().out


def test_eval_writes_report_and_log(tmp_path):
    from mcap.reader import make_reader

    swarm("eval", "--pursuers", "scripted", "--episodes", "3", "--out", str(tmp_path / "ev"))
    body = json.loads((tmp_path / "ev" / "report.json").read_text())
    assert body["episodes"] == 3
    with open(tmp_path / "ev" / "run.mcap", "rb") as f:
        topics = {channel.topic for _, channel, _ in make_reader(f).iter_messages()}
    assert any("eval" in t for t in topics)

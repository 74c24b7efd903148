"""`swarm sitl` end to end: prints its endpoints, runs an episode, reports it, exits."""

import subprocess
import sys

from swarm.cli import main


def test_swarm_sitl_runs_one_episode(tmp_path):
    scenario = tmp_path / "short.toml"
    scenario.write_text("time_limit_s = 20.0\nn_nfz = 2\n")
    proc = subprocess.run(
        [sys.executable, "-m", "swarm.cli", "sitl", "--scenario", str(scenario), "--base-port", "0",
         "--episodes", "1", "--enemy-delay", "0", "--speedup", "100", "--n-pursuers", "4",
         "--out", str(tmp_path / "run")],
        capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "vehicle sysid 4: tcp:127.0.0.1:" in out and "vehicle sysid 5" not in out
    assert "episode 0 (seed 0):" in out and "1 episodes" in out
    from logs.reader import open_run
    log = open_run(tmp_path / "run" / "run.mcap")
    assert not log.cut_short


def test_swarm_sitl_refuses_bad_flags(capsys):
    assert main(["sitl", "--bind", "localhost:x"]) == 2
    assert "--bind" in capsys.readouterr().err
    assert main(["sitl", "--home", "100,0"]) == 2

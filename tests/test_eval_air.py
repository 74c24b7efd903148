"""`swarm eval --air CONDITION`: the imperfect world in-process (`sim.air`), through the real entry point."""

import json

from tests.test_cli import swarm


def test_eval_in_the_air_reports_its_condition_and_flies_other_episodes():
    base = ("eval", "--pursuers", "hunting", "--episodes", "6", "--seed", "2000", "--json", "--no-log")
    clean = json.loads(swarm(*base).stdout)
    windy = json.loads(swarm(*base, "--air", "wind").stdout)
    ground = json.loads(swarm(*base, "--air", "wind", "--no-wind-estimate").stdout)
    assert "air" not in clean
    assert windy["air"]["condition"] == "wind" and windy["air"]["wind_m_s"] == [2.0, 2.0]
    assert windy["air"]["wind_aware"] is True and ground["air"]["wind_aware"] is False
    fields = ("success", "breach", "timeout")
    assert any(clean[k]["count"] != windy[k]["count"] for k in fields) or \
        clean["mean_time_to_capture_s"] != windy["mean_time_to_capture_s"]


def test_eval_refuses_a_condition_it_cannot_fly_in_process():
    proc = swarm("eval", "--air", "slow", "--episodes", "2", "--no-log", check=False)
    assert proc.returncode == 2 and "SITL only" in proc.stderr
    proc = swarm("eval", "--air", "gale", "--episodes", "2", "--no-log", check=False)
    assert proc.returncode == 2 and "expected one of" in proc.stderr
    proc = swarm("eval", "--no-wind-estimate", "--episodes", "2", "--no-log", check=False)
    assert proc.returncode != 0 and "--air" in proc.stderr

"""Rerun's own tools accept what we write: .rrd files verify, its MCAP loader turns Foxglove channels into
Rerun types, and analytics stay off inside the test's config directory."""

import subprocess
import sys
from pathlib import Path

from logs.rerun_sink import RerunSink
from logs.rerun_tools import analytics_enabled, verify_rrd, viewer_binary
from tests.logs.runs import write_demo_run

ROOT = Path(__file__).resolve().parent.parent.parent


def test_analytics_off_in_tests(rr_env):
    assert not analytics_enabled(rr_env)
    assert rr_env["XDG_CONFIG_HOME"].startswith(rr_env["HOME"])


def test_replayed_rrd_verifies(demo_run, tmp_path, rr_env):
    out = tmp_path / "replay.rrd"
    res = subprocess.run([str(Path(sys.executable).parent / "swarm"), "replay", str(demo_run), "--rrd", str(out)],
                         cwd=ROOT, env=rr_env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "replayed" in res.stdout and out.stat().st_size > 10_000
    ok, text = verify_rrd(out, rr_env)
    assert ok, text


def test_live_rrd_from_a_run_verifies(tmp_path, rr_env):
    from sim.config import ScenarioConfig

    rrd = tmp_path / "live.rrd"
    sink = RerunSink.create("live", rrd_path=rrd, cfg=ScenarioConfig())
    write_demo_run(tmp_path / "live.mcap", steps=40, rerun_sink=sink)
    sink.close()
    ok, text = verify_rrd(rrd, rr_env)
    assert ok, text


def test_rerun_mcap_convert_yields_foxglove_entities(demo_run, tmp_path, rr_env):
    rrd = tmp_path / "converted.rrd"
    binary = str(viewer_binary())
    conv = subprocess.run([binary, "mcap", "convert", str(demo_run), "-o", str(rrd)], env=rr_env,
                          capture_output=True, text=True, timeout=120)
    assert conv.returncode == 0, conv.stderr
    printed = subprocess.run([binary, "rrd", "print", str(rrd)], env=rr_env, capture_output=True, text=True,
                             timeout=120).stdout
    lines = printed.splitlines()

    def columns(entity):
        return " ".join(line for line in lines if f"- {entity} - data columns" in line)

    assert "InstancePoses3D:translations" in columns("/world/poses")
    assert "Transform3D:translation" in columns("/world/transforms")
    assert "TextLog:text" in columns("/log")
    assert "foxglove.SceneUpdate" in columns("/world/scene")
    assert "swarm.run" in columns("/__mcap_metadata")

"""A writer killed with SIGKILL leaves a readable file; a full queue drops and counts, never blocks."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from logs import schemas as S
from logs.errors import LogError
from logs.reader import open_run
from logs.runlog import RunLog

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent

WRITER = f"""
import sys
sys.path.insert(0, {str(HERE)!r})
from runs import write_demo_run
write_demo_run(__import__("pathlib").Path(sys.argv[1]), flush_interval_s=0.2, forever=True)
"""


def _cli(*args, env=None):
    return subprocess.run([str(Path(sys.executable).parent / "swarm"), *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=120, env=env)


def test_sigkilled_writer_leaves_readable_file(tmp_path, rr_env):
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path)], cwd=ROOT)
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and (not path.exists() or path.stat().st_size < 60_000):
            time.sleep(0.1)
        time.sleep(0.5)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    run = open_run(path)
    assert run.cut_short and run.end is None
    assert run.message_counts.get(S.T_WORLD_STATE, 0) >= 10
    n = sum(1 for m in run.messages() if m.decoded is not None)
    assert n == run.n_messages
    out = _cli("replay", str(path), "--rrd", str(tmp_path / "killed.rrd"), env=rr_env)
    assert out.returncode == 0, out.stderr
    assert "cut short" in out.stdout
    verify = subprocess.run([sys.executable, "-m", "rerun_cli", "rrd", "verify", str(tmp_path / "killed.rrd")],
                            env=rr_env, capture_output=True, text=True, timeout=60)
    assert verify.returncode == 0, verify.stdout + verify.stderr


def test_full_queue_drops_and_counts_without_blocking(tmp_path):
    log = RunLog.open(tmp_path / "slow.mcap", {"command": "test"}, queue_max=50)
    t0 = time.perf_counter()
    for k in range(5000):
        log.log_telemetry(1, "ATTITUDE", {"roll": 0.1, "pitch": 0.0, "yaw": k * 1e-3}, time_s=k * 0.01)
    per_call_us = (time.perf_counter() - t0) / 5000 * 1e6
    stats = log.close()
    assert stats["dropped"] > 0 and stats["dropped_by_topic"]["/vehicle/1/telemetry"] == stats["dropped"]
    assert stats["enqueued"] + stats["dropped"] == 5000
    assert per_call_us < 200, f"{per_call_us:.1f} us per call"
    run = open_run(tmp_path / "slow.mcap")
    assert not run.cut_short
    assert run.end["dropped"] == str(stats["dropped"])
    assert run.message_counts["/vehicle/1/telemetry"] == stats["enqueued"]
    assert "dropped" in run.describe()


def test_not_an_mcap_is_a_clear_error(tmp_path, rr_env):
    bad = tmp_path / "notes.mcap"
    bad.write_text("hello, not a log\n")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    for path, words in ((empty, "empty file"), (tmp_path / "nope.mcap", "no such file"), (tmp_path, "directory")):
        with pytest.raises(LogError, match=words):
            open_run(path)
    for command in ("replay", "view"):
        out = _cli(command, str(bad), env=rr_env)
        assert out.returncode == 2
        assert "not an MCAP file" in out.stderr and "Traceback" not in out.stderr, out.stderr

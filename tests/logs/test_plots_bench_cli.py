"""Plots from a training log, the log benchmark, and the viewer command's web mode binding."""

import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from PIL import Image

from logs.plots import training_series, write_plots
from logs.reader import open_run
from swarm.bench.log_rates import run_bench_log

ROOT = Path(__file__).resolve().parent.parent.parent
SWARM = str(Path(sys.executable).parent / "swarm")


def test_training_plots_and_eval_tables(demo_run, tmp_path):
    cols = training_series(open_run(demo_run))
    assert cols["generation"] == list(range(10)) and cols["fitness_max"][3] == 6.0
    paths = write_plots(demo_run, tmp_path / "plots")
    names = sorted(p.name for p in paths)
    assert names == ["eval_scripted_vs_chase.png", "training_curves.png"]
    for p in paths:
        img = np.asarray(Image.open(p).convert("L"), dtype=float)
        assert img.shape[0] > 100 and img.std() > 5, f"{p.name} looks blank"


def test_bench_log_reports_ratios(capsys):
    result = run_bench_log(json_out=False, n=3000)
    cases = result["cases"]
    assert cases["reference_mcap_bytes"]["ratio_to_reference"] == 1.0
    for name in ("runlog_mavlink", "runlog_telemetry", "runlog_world"):
        assert cases[name]["msgs_per_s"] > 0 and cases[name]["dropped"] == 0
    assert "msg/s" in capsys.readouterr().out


def _listening_addresses(port: int) -> set[str]:
    """Local addresses with a LISTEN socket on `port` (from /proc/net/tcp)."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.split(":")
            if state == "0A" and int(p, 16) == port:
                found.add(socket.inet_ntoa(bytes.fromhex(addr)[::-1]) if len(addr) == 8 else addr)
    return found


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_view_web_binds_localhost(demo_run, tmp_path, rr_env):
    web, grpc = _free_port(), _free_port()
    proc = subprocess.Popen([SWARM, "view", str(demo_run), "--web", "--port", str(web), "--grpc-port", str(grpc)],
                            cwd=ROOT, env={**rr_env, "BROWSER": "true"}, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 40
        while time.monotonic() < deadline and not _listening_addresses(web):
            assert proc.poll() is None, proc.stdout.read()
            time.sleep(0.3)
        addresses = _listening_addresses(web)
        assert addresses == {"127.0.0.1"}, addresses
        assert _listening_addresses(grpc) <= {"127.0.0.1"}
    finally:
        import os
        import signal

        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=20)

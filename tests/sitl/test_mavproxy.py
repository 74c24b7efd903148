"""MAVProxy (from PyPI, headless, commands on stdin) accepts a SITL vehicle as an ArduPilot copter."""

import os
import queue
import re
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

MAVPROXY = shutil.which("mavproxy.py") or str(Path(sys.executable).with_name("mavproxy.py"))


def _reader(stream, lines: queue.Queue) -> None:
    for line in iter(stream.readline, ""):
        lines.put(line)


def wait_for(lines: queue.Queue, pattern: str, seen: list[str], timeout_s: float = 20.0) -> re.Match:
    deadline = time.monotonic() + timeout_s
    rx = re.compile(pattern)
    while time.monotonic() < deadline:
        try:
            line = lines.get(timeout=0.2)
        except queue.Empty:
            continue
        seen.append(line)
        match = rx.search(line)
        if match:
            return match
    raise AssertionError(f"MAVProxy never printed /{pattern}/; output:\n{''.join(seen[-40:])}")


@pytest.mark.skipif(not Path(MAVPROXY).exists(), reason="MAVProxy not installed (pip install MAVProxy)")
def test_mavproxy_sees_an_ardupilot_copter_in_guided(serve, tmp_path):
    sitl = serve(speedup=2)
    env = {**os.environ, "HOME": str(tmp_path), "MAVLINK20": "1"}
    proc = subprocess.Popen(
        [sys.executable, MAVPROXY, "--master", sitl.endpoints[0]["tcp"], "--no-state",
         "--state-basedir", str(tmp_path), "--default-modules", "mode,param,fence,rally,wp,cmdlong,arm,adsb"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path, env=env)
    lines, seen = queue.Queue(), []
    threading.Thread(target=_reader, args=(proc.stdout, lines), daemon=True).start()
    try:
        wait_for(lines, r"Detected vehicle 1:1", seen)
        wait_for(lines, r"Mode STABILIZE", seen)           # named by MAVProxy's ArduCopter mode table
        proc.stdin.write("mode GUIDED\n")
        proc.stdin.flush()
        wait_for(lines, r"Mode GUIDED", seen)
        proc.stdin.write("status GLOBAL_POSITION_INT\n")
        proc.stdin.flush()
        match = wait_for(lines, r"GLOBAL_POSITION_INT \{.*lat : (-?\d+), lon : (-?\d+)", seen)
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
    lat, lon = sitl.options.origin.to_geodetic(sitl.world().pos_m[0, 0])
    assert abs(int(match.group(1)) / 1e7 - lat) < 1e-6 and abs(int(match.group(2)) / 1e7 - lon) < 1e-6
    assert sitl.vehicles[0].mode.value == "GUIDED"
    assert not any("fence breach" in line for line in seen)

"""MAVProxy (from PyPI, headless, commands on stdin) as a real peer: it sees an ArduPilot copter, and flies one
vehicle of a swarm on its own."""

import os
import queue
import re
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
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


def _mavproxy(endpoint: str, tmp_path):
    env = {**os.environ, "HOME": str(tmp_path), "MAVLINK20": "1"}
    proc = subprocess.Popen(
        [sys.executable, MAVPROXY, "--master", endpoint, "--no-state", "--state-basedir", str(tmp_path),
         "--default-modules", "mode,cmdlong,arm"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path, env=env)
    lines = queue.Queue()
    threading.Thread(target=_reader, args=(proc.stdout, lines), daemon=True).start()
    return proc, lines


def _say(proc, line: str) -> None:
    proc.stdin.write(line + "\n")
    proc.stdin.flush()


@pytest.mark.skipif(not Path(MAVPROXY).exists(), reason="MAVProxy not installed (pip install MAVProxy)")
def test_one_vehicle_of_three_flies_on_its_own(serve, tmp_path):
    """MAVProxy arms vehicle 2 of 3 in GUIDED and takes off: it flies (moves, reports IN_AIR and 30 m) while
    vehicles 1 and 3 sit on the ground; the enemy and the episode clock still wait for them."""
    sitl = serve(n_pursuers=3, speedup=4)
    start = sitl.world()
    proc, lines = _mavproxy(sitl.endpoints[1]["tcp"], tmp_path)
    seen: list[str] = []
    try:
        wait_for(lines, r"Detected vehicle 2:1", seen)
        _say(proc, "mode GUIDED")
        wait_for(lines, r"Mode GUIDED", seen)
        _say(proc, "arm throttle")
        wait_for(lines, r"ARMED", seen)
        _say(proc, "takeoff 30")
        wait_for(lines, r"Got COMMAND_ACK: NAV_TAKEOFF: ACCEPTED", seen)
        speeds = []
        for _ in range(12):                     # 3 s wall = 12 s simulated, inside GUID_TIMEOUT between setpoints
            _say(proc, "velocity 15 0 0")       # BODY_NED forward, as MAVProxy sends it (mask 0x0FC7)
            time.sleep(0.25)
            speeds.append(float(sitl.world().speed_m_s[0, 1]))
        _say(proc, "status EXTENDED_SYS_STATE")
        landed = wait_for(lines, r"EXTENDED_SYS_STATE \{.*landed_state : (\d+)", seen)
        _say(proc, "status GLOBAL_POSITION_INT")
        first = wait_for(lines, r"GLOBAL_POSITION_INT \{.*lat : (-?\d+), lon : (-?\d+).*relative_alt : (-?\d+)", seen)
        time.sleep(1.0)
        _say(proc, "status GLOBAL_POSITION_INT")
        second = wait_for(lines, r"GLOBAL_POSITION_INT \{.*lat : (-?\d+), lon : (-?\d+).*relative_alt : (-?\d+)", seen)
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
    assert int(landed.group(1)) == 2                                    # MAV_LANDED_STATE_IN_AIR
    assert int(first.group(3)) == 30_000 and int(second.group(3)) == 30_000   # mm above home
    assert first.group(1, 2) != second.group(1, 2), "the flying vehicle did not move on the wire"
    world, v1, v2, v3 = sitl.world(), *sitl.vehicles
    assert v2.in_air and not v1.in_air and not v3.in_air
    assert np.hypot(*(world.pos_m[0, 1] - start.pos_m[0, 1])) > 10.0
    # It follows its setpoints: 15 m/s asked, so it speeds up to the world's maximum (from its spawn speed).
    assert speeds[-1] == sitl.cfg.pursuer_speed_max_m_s > start.speed_m_s[0, 1], speeds
    assert world.pos_m[0, [0, 2]].tolist() == start.pos_m[0, [0, 2]].tolist()   # the others sit
    assert world.pos_m[0, -1].tolist() == start.pos_m[0, -1].tolist()           # the enemy waits ...
    assert int(world.step[0]) == 0 and not sitl.episode.started                  # ... and so does the clock
    assert v2.counters["setpoint"] >= 10 and v1.counters["setpoint"] == v3.counters["setpoint"] == 0

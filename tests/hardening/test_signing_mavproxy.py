"""MAVProxy (headless) against a signed SITL: refused without the key, in command once given the passphrase."""

from __future__ import annotations

import os
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from swarm.signing import passphrase_key
from tests.sitl.test_mavproxy import MAVPROXY, _reader, wait_for

PASSPHRASE = "correct-horse-battery-staple"


def test_passphrase_key_matches_mavproxy():
    pytest.importorskip("MAVProxy")
    from MAVProxy.modules.mavproxy_signing import SigningModule

    assert passphrase_key(PASSPHRASE) == SigningModule.passphrase_to_key(None, PASSPHRASE)


@pytest.mark.skipif(not Path(MAVPROXY).exists(), reason="MAVProxy not installed (pip install MAVProxy)")
def test_mavproxy_needs_the_passphrase_to_command_a_signed_vehicle(serve, tmp_path):
    sitl = serve(n_pursuers=1, speedup=2, signing_key=passphrase_key(PASSPHRASE))
    env = {**os.environ, "HOME": str(tmp_path), "MAVLINK20": "1"}
    proc = subprocess.Popen(
        [sys.executable, MAVPROXY, "--master", sitl.endpoints[0]["tcp"], "--no-state",
         "--state-basedir", str(tmp_path), "--default-modules", "mode,signing,cmdlong,arm"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path, env=env)
    lines, seen = queue.Queue(), []
    threading.Thread(target=_reader, args=(proc.stdout, lines), daemon=True).start()

    def say(line: str) -> None:
        proc.stdin.write(line + "\n")
        proc.stdin.flush()

    try:
        wait_for(lines, r"Detected vehicle 1:1", seen)         # signed telemetry reads fine without the key
        say("mode GUIDED")
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline and sitl.stats().get("unsigned", 0) < 2:
            time.sleep(0.05)
        time.sleep(0.5)
        assert sitl.vehicles[0].mode.value == "STABILIZE"     # unsigned SET_MODE refused
        say(f"signing key {PASSPHRASE}")
        wait_for(lines, r"Setup signing key", seen)
        say("mode GUIDED")
        wait_for(lines, r"Mode GUIDED", seen)
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
    assert sitl.vehicles[0].mode.value == "GUIDED"
    assert sitl.stats().get("unsigned", 0) >= 2 and sitl.stats().get("bad_signature", 0) == 0

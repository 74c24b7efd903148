"""`swarm demo --per-vehicle-origin` flies the same episode as `swarm demo`: each vehicle reports its own EKF origin
and local positions around it, the bridge places each from its own, and the flight is the same to the bit (the
picture, drawn from the SITL's trajectories, is byte for byte the same)."""

from __future__ import annotations

import re

from tests.test_cli import swarm


def _outcome(stdout: str) -> str:
    line = next(x for x in stdout.splitlines() if x.startswith("outcome:"))
    return re.sub(r"\([0-9.]+ s wall\)", "", line)


def test_per_vehicle_origin_demo_is_the_same_episode(tmp_path):
    shared = swarm("demo", "--no-log", "--out", str(tmp_path / "shared"))
    own = swarm("demo", "--no-log", "--per-vehicle-origin", "--out", str(tmp_path / "own"))
    assert _outcome(own.stdout) == _outcome(shared.stdout)
    ticks = lambda out: re.search(r"bridge: +(\d+) ticks", out).group(1)   # noqa: E731
    assert ticks(own.stdout) == ticks(shared.stdout)
    assert own.stdout.count("own EKF origin") >= 3 and "own EKF origin" not in shared.stdout
    assert (tmp_path / "own" / "demo.png").read_bytes() == (tmp_path / "shared" / "demo.png").read_bytes()

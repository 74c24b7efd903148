"""Hostile telemetry into the bridge (injected after real frames of a lockstep SITL): the flight must equal a clean
one bit for bit, and the bridge must not stop."""

from __future__ import annotations

import pytest

from policies.scripted import evader, pursuers
from swarm.fuzz.bridge import fuzz_bridge
from swarm.fuzz.frames import HostileTelemetry

NOT_NAN = tuple(k for k in HostileTelemetry.KINDS if k != "nan_telemetry")


def test_broken_spoofed_and_unknown_telemetry_changes_nothing(cfg):
    report = fuzz_bridge(cfg, pursuers, evader, steps=50, seed=3, n_pursuers=3, rate=0.3, kinds=NOT_NAN)
    assert report.ok, report.findings
    assert report.steps == 50 and report.injected > 100 and set(report.by_kind) == set(NOT_NAN)
    assert report.bad_frames_counted > 0 and report.ignored_counted > 0


def test_nan_telemetry_is_refused_and_the_flight_goes_on(cfg):
    report = fuzz_bridge(cfg, pursuers, evader, steps=30, seed=4, n_pursuers=3, rate=0.05,
                         kinds=("nan_telemetry",))
    assert report.ok, report.findings

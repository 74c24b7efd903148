"""Hostile input against the SITL over real sockets: no crash, no state change, every refusal counted."""

from __future__ import annotations

import os

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from policies.scripted import evader
from swarm.fuzz import frames as ff
from swarm.fuzz.sitl import FuzzReport, FuzzTarget, run_fuzz, run_items, sitl_state

SMALL_KINDS = sorted(set(ff.kinds(signed=False)) - {"flood_bytes", "flood_frames"})


def test_hypothesis_drawn_hostile_frames_change_nothing(cfg):
    with FuzzTarget(cfg, evader, n_pursuers=3, seed=3) as target:
        report = FuzzReport()
        state = {"baseline": sitl_state(target.sitl)}

        @settings(max_examples=200, deadline=None, database=None, derandomize=True,
                  suppress_health_check=list(HealthCheck))
        @given(kind=st.sampled_from(SMALL_KINDS), vehicle=st.integers(0, 2),
               rng=st.randoms(use_true_random=False))
        def one(kind, vehicle, rng):
            frames = ff.draw(kind, rng, target.contexts[vehicle])
            state["baseline"] = run_items(target, [(kind, vehicle, frames)], report, state["baseline"])
            assert report.crashes == 0, report.findings
            assert report.state_changes == 0, report.findings

        one()
    assert report.items >= 200


def test_bounded_fuzz_run_finds_no_crash_and_no_state_change(cfg):
    report = run_fuzz(cfg, evader, seconds=3.0, seed=11)
    assert report.ok, report.findings
    assert report.frames > 2000 and set(report.by_kind) >= set(ff.kinds(signed=False))
    for counter in ("bad_frame", "unknown_message", "bad_setpoint", "refused_command", "other_target",
                    "refused_param_set", "mission_refused", "bad_stream_request"):
        assert report.refusals.get(counter, 0) > 0, (counter, report.refusals)


def test_bounded_fuzz_of_a_signed_sitl(cfg):
    report = run_fuzz(cfg, evader, seconds=2.0, seed=12, signing_key=os.urandom(32))
    assert report.ok, report.findings
    assert set(report.by_kind) >= set(ff.SIGNED_KINDS)
    for counter in ("unsigned", "bad_signature", "replayed", "bad_setpoint", "refused_command"):
        assert report.refusals.get(counter, 0) > 0, (counter, report.refusals)


def test_the_harness_sees_a_state_change_and_a_dead_sitl(cfg):
    """The figures mean something: a valid command does change the state, a stopped SITL is a crash."""
    with FuzzTarget(cfg, evader, n_pursuers=3, seed=5) as target:
        report = FuzzReport()
        baseline = sitl_state(target.sitl)
        ctx = target.contexts[2]
        valid = ctx.pack(ff.valid_control(ff.new_rng(0), ctx))
        baseline = run_items(target, [("valid_control", 2, [valid])], report, baseline)
        assert report.state_changes == 1 and report.crashes == 0
        target.sitl.stop()
        target.probe_timeout_s = 0.5
        run_items(target, [("random_bytes", 0, [b"\x00"])], report, baseline)
        assert report.crashes == 1

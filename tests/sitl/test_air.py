"""The imperfect world (`sim.sitl.air`): each effect does what it says on a SITL served over real TCP sockets and read
with pymavlink, and with everything off the SITL sends exactly what it sent without an air model."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from sim.sitl.air import Air, AirOptions
from sim.sitl.wire import mavlink as M
from tests.sitl.client import Client


def test_bad_options_are_refused_with_their_names():
    with pytest.raises(ValueError, match="latency_s.*loss"):
        AirOptions(latency_s=-1.0, loss=1.0)
    with pytest.raises(ValueError, match="noise_tau_s"):
        AirOptions(noise_tau_s=0.0)
    with pytest.raises(ValueError, match="wind"):
        AirOptions(wind_enu_m_s=(math.nan, 0.0))
    assert not AirOptions(seed=5, noise_tau_s=3.0).active
    assert AirOptions(latency_s=0.1).active and AirOptions(duplicate=0.1).active


def test_an_air_model_with_nothing_on_is_no_air_model(serve):
    """Off means the SITL serves exactly as without one: no model is built, no message goes through it."""
    assert serve(n_pursuers=1, air=AirOptions(seed=5)).air is None
    assert serve(n_pursuers=1, air=AirOptions(latency_s=0.1)).air is not None


def test_latency_reports_the_state_that_long_ago_linearly_between_steps():
    air = Air(AirOptions(latency_s=0.2), [0])
    for k in range(4):       # steps 0.5 s apart, moving east at 10 m/s
        air.record(0, k * 500_000, (5.0 * k, 0.0), 10.0, 0.0, 0.0, True)
        air.record(-1, k * 500_000, (0.0, 0.0), 0.0, 0.0, 0.0, True)
    r = air.report(0, 1_500_000)                # 0.2 s before the last step: 60% of the way from step 2 to 3
    assert r.pos_enu_m == pytest.approx((13.0, 0.0))
    assert air.report(0, 1_700_000).pos_enu_m == pytest.approx((15.0, 0.0))
    assert len(air.history[0]) <= 3            # only what a later report can still reach is kept
    early = Air(AirOptions(latency_s=0.2), [0])
    early.record(0, 0, (0.0, 0.0), 10.0, 0.0, 0.0, True)
    assert early.report(0, 100_000).pos_enu_m == (0.0, 0.0)        # before the first state: the first state


def test_gps_noise_has_the_asked_spread_and_wanders():
    air = Air(AirOptions(gps_noise_m=1.0, noise_tau_s=2.0, seed=3), [0])
    samples = []
    for k in range(4000):
        air.advance(0.5)
        air.record(0, k * 500_000, (0.0, 0.0), 0.0, 0.0, 0.0, True)
        samples.append(air.report(0, k * 500_000).pos_enu_m)
    s = np.array(samples)
    assert 0.8 < s.std(axis=0).min() and s.std(axis=0).max() < 1.2
    lag1 = np.corrcoef(s[1:, 0], s[:-1, 0])[0, 1]
    assert lag1 == pytest.approx(math.exp(-0.25), abs=0.05)   # Gauss-Markov: correlation exp(-dt / tau)


def test_the_same_seed_gives_the_same_noise_and_another_seed_other_noise():
    def draw(seed):
        air = Air(AirOptions(gps_noise_m=1.0, gust_m_s=0.5, loss=0.3, seed=seed), [0, 1])
        out = []
        for k in range(20):
            air.advance(0.5)
            out.append((tuple(air.wind_m_s()), air.copies(), air.pos_noise[1].value.tolist()))
        return out
    assert draw(1) == draw(1) and draw(1) != draw(2)


def test_loss_and_duplication_rates():
    air = Air(AirOptions(loss=0.1, duplicate=0.2, seed=9), [0])
    copies = np.array([air.copies() for _ in range(20_000)])
    assert (copies == 0).mean() == pytest.approx(0.1, abs=0.01)
    assert (copies == 2).mean() == pytest.approx(0.9 * 0.2, abs=0.01)
    assert air.counters["telemetry_dropped"] == (copies == 0).sum()


def _fly(serve, air: AirOptions, wall_s: float = 1.5, send=None):
    """Vehicle 1 alone, armed in GUIDED, taken off and flown by `send(client, cfg)` (default: east at full speed,
    velocity + yaw); the LOCAL_POSITION_NED it streams at 2 Hz (simulated) for wall_s at x20."""
    sitl = serve(n_pursuers=1, seed=4, speedup=20.0, air=air)
    c = Client(sitl.endpoints[0]["tcp"])
    send = send or (lambda c, cfg: c.velocity_yaw(1, 0.0, cfg.pursuer_speed_max_m_s, math.pi / 2))   # NED: east
    try:
        c.interval(M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 2.0)
        c.set_mode_guided(), c.arm()
        c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 30)
        msgs, end = [], time.monotonic() + wall_s
        while time.monotonic() < end:
            send(c, sitl.cfg)
            try:
                msgs.append(c.recv("LOCAL_POSITION_NED", timeout_s=0.2))
            except TimeoutError:
                pass
        return msgs, sitl
    finally:
        c.close()


def _coast(c, cfg):
    """Acceleration + yaw-rate setpoint of zero: keep speed and heading (no wind correction in this mode)."""
    c.send(M.MAVLink_set_position_target_local_ned_message(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0x043F, 0, 0, 0, 0, 0, 0,
                                                           0.0, 0.0, 0, 0, 0.0))


def test_wind_pushes_a_vehicle_that_does_not_correct(serve):
    still, _ = _fly(serve, AirOptions(), send=_coast)
    windy, sitl = _fly(serve, AirOptions(wind_enu_m_s=(0.0, 2.0)), send=_coast)      # toward the north
    gain = np.mean([m.vx for m in windy[len(windy) // 2:]]) - np.mean([m.vx for m in still[len(still) // 2:]])
    assert gain == pytest.approx(2.0, abs=0.3)                                        # NED vx: north
    assert sitl.air is not None and sitl.air.options.windy


def test_velocity_setpoints_are_tracked_over_the_ground_by_crabbing(serve):
    """As an autopilot's velocity controller does: east at 1.5 m/s in a 1 m/s wind toward the north gives an
    eastward ground track, the vehicle heading into the wind (south of east: air velocity (1.5, -1) m/s ENU)."""
    east = lambda c, cfg: c.velocity_yaw(1, 0.0, 1.5, math.pi / 2)                    # noqa: E731
    msgs, sitl = _fly(serve, AirOptions(wind_enu_m_s=(0.0, 1.0)), send=east)
    late = msgs[len(msgs) // 2:]
    assert np.mean([m.vy for m in late]) == pytest.approx(1.5, abs=0.1)               # east over the ground
    assert abs(np.mean([m.vx for m in late])) < 0.1
    assert sitl.vehicles[0].kin.heading_enu_rad == pytest.approx(math.atan2(-1.0, 1.5), abs=0.05)


def test_lost_telemetry_is_counted_and_missing_on_the_wire(serve):
    clean, _ = _fly(serve, AirOptions())
    lossy, sitl = _fly(serve, AirOptions(loss=0.5, seed=1))
    assert sitl.air.counters["telemetry_dropped"] > 0 and sitl.air.counters["setpoints_dropped"] > 0
    assert len(lossy) < 0.8 * len(clean)


def test_a_telemetry_period_floor_slows_every_stream(serve):
    fast, _ = _fly(serve, AirOptions())
    slow, _ = _fly(serve, AirOptions(telemetry_period_s=1.0))
    assert len(slow) < 0.7 * len(fast)


def test_each_vehicle_reports_its_wind_estimate_as_ardupilot_and_px4_do(serve):
    """WIND (ArduPilot: where it comes FROM, deg) and WIND_COV (PX4: the air's velocity, NED) carry the air model's
    estimate, which the bridge reads back as the same ENU vector; in still air both say zero."""
    from bridge.vehicle import wind_enu
    for options, expect_enu in ((AirOptions(wind_enu_m_s=(1.5, -2.0)), (1.5, -2.0)), (AirOptions(), (0.0, 0.0))):
        sitl = serve(n_pursuers=1, air=options)
        c = Client(sitl.endpoints[0]["tcp"])
        try:
            c.recv("HEARTBEAT")
            for msg_id in (M.MAVLINK_MSG_ID_WIND, M.MAVLINK_MSG_ID_WIND_COV):
                assert c.interval(msg_id, 2.0) == M.MAV_RESULT_ACCEPTED
            wind, cov = c.recv("WIND"), c.recv("WIND_COV")
        finally:
            c.close()
        assert wind_enu(wind) == pytest.approx(expect_enu, abs=1e-5)
        assert wind_enu(cov) == pytest.approx(expect_enu, abs=1e-6)
        if expect_enu != (0.0, 0.0):    # a wind toward the south-east comes from the north-west: 323.1 deg
            assert wind.direction == pytest.approx(math.degrees(math.atan2(-1.5, 2.0)) % 360, abs=1e-3)
            assert (cov.wind_x, cov.wind_y) == pytest.approx((-2.0, 1.5))


def test_the_wind_estimate_follows_the_wind_with_a_lag():
    air = Air(AirOptions(wind_enu_m_s=(2.0, 0.0), gust_m_s=1.0, gust_tau_s=5.0, seed=4), [0])
    estimates, winds = [], []
    for _ in range(2000):
        air.advance(0.5)
        estimates.append(air.wind_estimate.copy())
        winds.append(air.wind_m_s().copy())
    estimates, winds = np.array(estimates), np.array(winds)
    assert np.allclose(estimates.mean(axis=0), (2.0, 0.0), atol=0.3)
    assert estimates.std(axis=0).max() < winds.std(axis=0).min()     # smoother than the gusts
    assert np.abs(estimates - winds).max() > 0.1                     # but not the wind itself

"""A vehicle that reports a wind estimate is flown in the air mass: the bridge's snapshot holds air velocities
(the enemy's too) and its velocity setpoints add the wind back, with the same arithmetic as `sim.air`."""

import math

import numpy as np
import pytest

from bridge.setpoints import velocity_target
from bridge.vehicle import Sample, wind_enu
from bridge.wire import mavlink as M
from sim import frames
from sim.air import air_frame, ground_velocity
from sim.config import ScenarioConfig

CFG = ScenarioConfig()


def _sample(vel_ned, wind=None):
    return Sample(1000, (10.0, 20.0), vel_ned, 0.3, wind)


def test_still_air_or_no_estimate_flies_over_the_ground_as_before():
    for wind in (None, (0.0, 0.0)):
        s = _sample((1.0, 2.0), wind)
        assert not s.windy
        assert s.flown() == (s.speed_m_s, s.heading_enu_rad)
        t = velocity_target((0.4, 0.1), s, CFG, CFG.dt_s)
        assert t == velocity_target((0.4, 0.1), _sample((1.0, 2.0)), CFG, CFG.dt_s)


def test_in_a_wind_the_state_is_the_air_velocity_and_the_setpoint_adds_the_wind_back():
    wind = (1.0, -0.5)                                       # ENU: toward the east-south-east
    s = _sample((0.5, 2.5), wind)                            # NED ground velocity: (north 0.5, east 2.5)
    speed, heading = s.flown()
    air_enu = np.array([2.5, 0.5]) - wind
    assert speed == pytest.approx(math.hypot(*air_enu))
    assert heading == pytest.approx(math.atan2(air_enu[1], air_enu[0]))
    t = velocity_target((0.0, 0.0), s, CFG, CFG.dt_s)        # hold: the same air velocity, so the same ground one
    assert (t.vn_m_s, t.ve_m_s) == pytest.approx((0.5, 2.5))
    assert t.yaw_ned_rad == pytest.approx(float(frames.heading_enu_to_yaw_ned(heading)))   # the nose, not the track
    t = velocity_target((1.0, 0.0), s, CFG, CFG.dt_s)        # +1 m/s^2 for 0.5 s: air speed + 0.5 m/s
    ground = ground_velocity(np.float64(speed + 0.5), np.float64(heading), np.asarray(wind))
    assert (t.ve_m_s, t.vn_m_s) == pytest.approx(tuple(ground))


def test_the_air_frame_and_back_is_the_identity():
    rng = np.random.default_rng(2)
    speed, heading, wind = rng.uniform(0.5, 4, 50), rng.uniform(-math.pi, math.pi, 50), rng.normal(0, 1.5, (50, 2))
    air_speed, air_heading = air_frame(speed, heading, wind)
    back = ground_velocity(air_speed, air_heading, wind)
    np.testing.assert_allclose(back, speed[:, None] * np.stack([np.cos(heading), np.sin(heading)], -1), atol=1e-12)


def test_wind_messages_read_as_enu_vectors():
    assert wind_enu(M.MAVLink_wind_message(0.0, 2.0, 0.0)) == pytest.approx((0.0, -2.0))     # from the north
    assert wind_enu(M.MAVLink_wind_message(270.0, 1.0, 0.0)) == pytest.approx((1.0, 0.0))    # from the west
    cov = M.MAVLink_wind_cov_message(0, 1.0, -3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)             # north 1, east -3
    assert wind_enu(cov) == pytest.approx((-3.0, 1.0))

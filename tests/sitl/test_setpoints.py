"""Setpoint decoding and the setpoint -> action rule, by hand."""

import math

import pytest

from sim.sitl import setpoints as sp
from sim.sitl.wire import mavlink as M


def msg(mask, frame=M.MAV_FRAME_LOCAL_NED, vx=0.0, vy=0.0, afx=0.0, afy=0.0, yaw=0.0, yaw_rate=0.0):
    return M.MAVLink_set_position_target_local_ned_message(0, 1, 1, frame, mask, 0, 0, 0, vx, vy, 0, afx, afy, 0,
                                                           yaw, yaw_rate)


def test_ardupilot_masks():
    assert sp.MASK_VELOCITY_YAW == 0x09C7 and sp.MASK_VELOCITY_YAW_RATE == 0x05C7
    assert sp.MASK_ACCEL_YAW_RATE == 0x043F and sp.MASK_VELOCITY == 0x0DC7 and sp.MASK_ACCEL == 0x0C3F


def test_velocity_yaw_north_from_east_heading():
    # Flying east (ENU heading 0) at 1 m/s; command 2 m/s north with yaw 0 (north): ENU heading pi/2.
    a_v, rate = sp.to_action(sp.decode(msg(0x09C7, vx=2.0, yaw=0.0)), 1.0, 0.0, 0.5)
    assert a_v == pytest.approx((2.0 - 1.0) / 0.5)
    assert rate == pytest.approx((math.pi / 2) / 0.5)


def test_velocity_yaw_rate_sign_flips_to_enu():
    a_v, rate = sp.to_action(sp.decode(msg(0x05C7, vx=0.0, vy=1.5, yaw_rate=0.2)), 1.5, 0.0, 0.5)
    assert a_v == pytest.approx(0.0) and rate == pytest.approx(-0.2)  # clockwise in NED is negative in ENU


def test_velocity_only_faces_velocity():
    _, rate = sp.to_action(sp.decode(msg(0x0DC7, vx=-1.0, vy=0.0)), 1.0, 0.0, 1.0)  # south: ENU -pi/2
    assert rate == pytest.approx(-math.pi / 2)


def test_body_frame_velocity_rotates_with_yaw():
    # heading north (ENU pi/2, yaw 0): body forward 2 m/s keeps heading, speed from |v|
    a_v, rate = sp.to_action(sp.decode(msg(0x0DC7, frame=M.MAV_FRAME_BODY_NED, vx=2.0)), 1.0, math.pi / 2, 0.5)
    assert a_v == pytest.approx(2.0) and rate == pytest.approx(0.0, abs=1e-12)


def test_accel_body_and_local():
    a_v, rate = sp.to_action(sp.decode(msg(0x043F, frame=M.MAV_FRAME_BODY_NED, afx=0.7, yaw_rate=-0.3)),
                             1.0, 1.0, 0.5)
    assert a_v == pytest.approx(0.7) and rate == pytest.approx(0.3)
    # LOCAL_NED: 1 m/s^2 north while heading east: no tangential component
    a_v, _ = sp.to_action(sp.decode(msg(0x043F, afx=1.0)), 1.0, 0.0, 0.5)
    assert a_v == pytest.approx(0.0, abs=1e-12)


def test_body_offset_yaw_is_relative():
    # heading east (yaw pi/2 NED); relative yaw +0.1 (clockwise) -> ENU heading -0.1
    _, rate = sp.to_action(sp.decode(msg(0x09C7, frame=M.MAV_FRAME_BODY_OFFSET_NED, vx=1.0, yaw=0.1)),
                           1.0, 0.0, 1.0)
    assert rate == pytest.approx(-0.1)


@pytest.mark.parametrize("kw", [
    dict(mask=0x09C7, vx=float("nan")), dict(mask=0x09C7, vx=1e6), dict(mask=0x05C7, yaw_rate=float("inf")),
    dict(mask=0x0DF8), dict(mask=0x0C00), dict(mask=0x0FFF), dict(mask=0x09C7, frame=99),
])
def test_refused(kw):
    mask = kw.pop("mask")
    with pytest.raises(sp.SetpointError):
        sp.decode(msg(mask, **kw))


def test_nan_in_ignored_fields_is_fine():
    s = sp.decode(msg(0x09C7, vx=1.0, afx=float("nan"), yaw_rate=float("nan")))
    assert s.control is sp.Control.VELOCITY and s.heading is sp.Heading.YAW


def test_hold_circles_at_min_speed():
    assert sp.hold_action(2.0, 1.0, 0.5, 0.5) == (pytest.approx(-2.0), 0.5)


from hypothesis import given, settings, strategies as st  # noqa: E402
import numpy as np  # noqa: E402

from sim import frames  # noqa: E402


@settings(max_examples=300, deadline=None)
@given(v=st.floats(1.0, 2.5), heading=st.floats(-math.pi, math.pi), a=st.floats(-1.0, 1.0),
       rate=st.floats(-math.pi / 6, math.pi / 6), dt=st.sampled_from([0.1, 0.5, 1.0]))
def test_integrated_velocity_yaw_gives_back_the_action(v, heading, a, rate, dt):
    """A client integrating (a, rate) over one step and sending velocity + yaw (float32 on the wire) makes the
    SITL apply the same (a, rate), to float32 rounding."""
    v_next, h_next = v + a * dt, heading + rate * dt
    vel_ned = frames.enu_to_ned(frames.velocity_enu(v_next, h_next))
    yaw = float(frames.heading_enu_to_yaw_ned(h_next))
    wire = [float(np.float32(x)) for x in (*vel_ned, yaw)]
    got = sp.to_action(sp.decode(msg(0x09C7, vx=wire[0], vy=wire[1], yaw=wire[2])), v, heading, dt)
    assert got[0] == pytest.approx(a, abs=1e-5 / dt) and got[1] == pytest.approx(rate, abs=1e-5 / dt)

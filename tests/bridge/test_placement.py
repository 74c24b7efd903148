"""Placing each vehicle in the battlefield frame (`bridge.placement`): from the shared EKF origin, from its own,
or from GLOBAL_POSITION_INT where it reports none; and the errors that say what to pass."""

from __future__ import annotations

import pytest

from bridge.errors import BridgeError
from bridge.placement import Source, place_vehicles
from bridge.vehicle import VehicleState
from sim import frames
from sim.sitl.geo import Origin
from sim.sitl.wire import mavlink as M, new_codec

CORNER = (-35.363261, 149.16523)
GRID = frames.wire_grid_m(500.0, 500.0)


def test_one_shared_origin_is_the_corner_and_changes_nothing():
    corner, placed = place_vehicles([CORNER, CORNER], ["vehicle 1", "vehicle 2"], GRID)
    assert corner == CORNER and {p.source for p in placed} == {Source.SHARED_ORIGIN}
    assert placed[0].local_to_battlefield_ned(12.5, -3.25) == (12.5, -3.25)


def test_different_origins_need_the_corner_and_say_how_to_give_it():
    other = (CORNER[0] + 0.001, CORNER[1])
    with pytest.raises(BridgeError, match=r"different EKF origins.*vehicle 2 \(-35.3622610.*--battlefield-origin"):
        place_vehicles([CORNER, other], ["vehicle 1", "vehicle 2"], GRID)
    with pytest.raises(BridgeError, match="no vehicle reports GPS_GLOBAL_ORIGIN.*--battlefield-origin"):
        place_vehicles([None, None], ["vehicle 1", "vehicle 2"], GRID)


def test_own_origins_are_placed_where_the_origin_lies_in_the_battlefield():
    start = Origin(*CORNER).to_deg_e7((120.0, 340.0))            # a vehicle whose EKF origin is its start point
    own = (start[0] / 1e7, start[1] / 1e7)
    corner, placed = place_vehicles([own, None], ["vehicle 1", "vehicle 2"], GRID, CORNER)
    assert [p.source for p in placed] == [Source.OWN_ORIGIN, Source.GLOBAL_POSITION]
    east, north = placed[0].offset_enu_m
    assert east == pytest.approx(120.0, abs=0.02) and north == pytest.approx(340.0, abs=0.02)   # 1e-7 deg origin
    assert placed[0].local_to_battlefield_ned(-40.0, 5.0) == (north - 40.0, east + 5.0)
    assert "own EKF origin" in placed[0].describe() and "GLOBAL_POSITION_INT" in placed[1].describe()
    with pytest.raises(ValueError):
        placed[1].local_to_battlefield_ned(0.0, 0.0)


def _wire(msg):
    """msg through real MAVLink 2 framing, as the bridge receives it."""
    codec = new_codec(1, 1)
    return new_codec(255, 190).parse_buffer(msg.pack(codec))[0]


def test_a_vehicle_without_origin_flies_on_its_gps_position():
    _, (placement,) = place_vehicles([None], ["vehicle 1"], GRID, CORNER)
    v = VehicleState(0, "tcp:127.0.0.1:1")
    v.placement = placement
    v.handle(_wire(M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 3, 3)), 0.0)
    lat, lon = Origin(*CORNER).to_deg_e7((250.0, 100.0))
    v.handle(_wire(M.MAVLink_local_position_ned_message(1000, 999.0, 999.0, -30.0, 0.0, 0.0, 0.0)), 0.0)
    assert v.sample() is None                                   # LOCAL_POSITION_NED alone places nothing
    v.handle(_wire(M.MAVLink_global_position_int_message(1000, lat, lon, 0, 30000, 150, -250, 0, 0)), 0.0)
    v.handle(_wire(M.MAVLink_attitude_message(1000, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0)), 0.0)
    s = v.sample()
    assert v.sample_time_ms() == 1000 and s.time_ms == 1000
    assert s.pos_ned_m == pytest.approx((100.0, 250.0), abs=0.02) and s.vel_ned_m_s == (1.5, -2.5)
    assert s.yaw_ned_rad == pytest.approx(0.5)

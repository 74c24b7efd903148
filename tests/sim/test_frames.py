import numpy as np
import pytest

from sim import frames


def test_enu_ned_swap_both_ways():
    enu = np.array([[3.0, 4.0], [-1.0, 2.0]])
    ned = frames.enu_to_ned(enu)
    assert ned.tolist() == [[4.0, 3.0], [2.0, -1.0]]
    assert frames.ned_to_enu(ned).tolist() == enu.tolist()


@pytest.mark.parametrize("heading_deg, yaw_deg", [(0, 90), (90, 0), (180, -90), (-90, 180), (45, 45)])
def test_heading_yaw(heading_deg, yaw_deg):
    yaw = frames.heading_enu_to_yaw_ned(np.radians(heading_deg))
    assert np.degrees(frames.wrap_pi(yaw - np.radians(yaw_deg))) == pytest.approx(0.0, abs=1e-9)
    back = frames.yaw_ned_to_heading_enu(yaw)
    assert np.degrees(frames.wrap_pi(back - np.radians(heading_deg))) == pytest.approx(0.0, abs=1e-9)


def test_turn_rate_sign_flips():
    assert frames.rate_enu_to_ned(0.3) == pytest.approx(-0.3)
    assert frames.rate_ned_to_enu(frames.rate_enu_to_ned(0.3)) == pytest.approx(0.3)


def test_geodetic_round_trip_and_scale():
    home = (47.397742, 8.545594)
    xy = np.array([[0.0, 0.0], [500.0, 0.0], [0.0, 500.0], [123.4, -321.0]])
    lat, lon = frames.enu_to_geodetic(xy, *home)
    assert lat[0] == home[0] and lon[0] == home[1]
    assert lat[2] - home[0] == pytest.approx(np.degrees(500 / frames.EARTH_RADIUS_M))
    assert lat[1] == pytest.approx(home[0]) and lon[1] > home[1]  # east moves longitude only
    back = frames.geodetic_to_enu(lat, lon, *home)
    np.testing.assert_allclose(back, xy, atol=1e-6)


def test_wrap_pi_range():
    a = frames.wrap_pi(np.array([np.pi, -np.pi, 3 * np.pi, 7.0, -7.0]))
    assert np.all(a >= -np.pi) and np.all(a < np.pi)

"""Frame conversions, in one place: the world's ENU, MAVLink's NED, and geodetic latitude/longitude.

- ENU (the world): x east, y north; heading counter-clockwise from east (the paper's alpha).
- NED (MAVLink LOCAL_NED): x north, y east, z down; yaw clockwise from north.
- Geodetic: WGS-84 latitude/longitude in degrees around a fixed home, on a local tangent plane
  (equirectangular). The battlefield is 500 m across, where the approximation error is below 1 mm.
"""

from __future__ import annotations

import math

import numpy as np

EARTH_RADIUS_M = 6378137.0  # WGS-84 equatorial radius


def wrap_pi(angle_rad):
    """Wrap an angle to [-pi, pi)."""
    return (np.asarray(angle_rad) + np.pi) % (2 * np.pi) - np.pi


def enu_to_ned(xy_enu):
    """[..., 2] (east, north) -> [..., 2] (north, east)."""
    xy_enu = np.asarray(xy_enu)
    return xy_enu[..., ::-1].copy()


def ned_to_enu(xy_ned):
    """[..., 2] (north, east) -> [..., 2] (east, north)."""
    xy_ned = np.asarray(xy_ned)
    return xy_ned[..., ::-1].copy()


def heading_enu_to_yaw_ned(heading_enu_rad):
    """ENU heading (CCW from east) -> NED yaw (CW from north), wrapped to [-pi, pi)."""
    return wrap_pi(np.pi / 2 - np.asarray(heading_enu_rad))


def yaw_ned_to_heading_enu(yaw_ned_rad):
    """NED yaw (CW from north) -> ENU heading (CCW from east), wrapped to [-pi, pi)."""
    return wrap_pi(np.pi / 2 - np.asarray(yaw_ned_rad))


def rate_enu_to_ned(heading_rate_enu_rad_s):
    """A turn rate CCW (ENU, about +z up) is a negative yaw rate in NED (about +z down)."""
    return -np.asarray(heading_rate_enu_rad_s)


def rate_ned_to_enu(yaw_rate_ned_rad_s):
    return -np.asarray(yaw_rate_ned_rad_s)


def velocity_enu(speed_m_s, heading_enu_rad):
    """Speed along an ENU heading -> [..., 2] (v_east, v_north) m/s."""
    speed_m_s, heading_enu_rad = np.asarray(speed_m_s), np.asarray(heading_enu_rad)
    return np.stack([speed_m_s * np.cos(heading_enu_rad), speed_m_s * np.sin(heading_enu_rad)], axis=-1)


def enu_to_geodetic(xy_enu_m, home_lat_deg: float, home_lon_deg: float):
    """[..., 2] ENU metres from home -> ([...] latitude deg, [...] longitude deg)."""
    xy = np.asarray(xy_enu_m, dtype=np.float64)
    lat = home_lat_deg + np.degrees(xy[..., 1] / EARTH_RADIUS_M)
    lon = home_lon_deg + np.degrees(xy[..., 0] / (EARTH_RADIUS_M * math.cos(math.radians(home_lat_deg))))
    return lat, lon


def geodetic_to_enu(lat_deg, lon_deg, home_lat_deg: float, home_lon_deg: float):
    """Latitude/longitude deg -> [..., 2] ENU metres from home (inverse of `enu_to_geodetic`)."""
    north = np.radians(np.asarray(lat_deg, dtype=np.float64) - home_lat_deg) * EARTH_RADIUS_M
    east = (np.radians(np.asarray(lon_deg, dtype=np.float64) - home_lon_deg)
            * EARTH_RADIUS_M * math.cos(math.radians(home_lat_deg)))
    return np.stack([east, north], axis=-1)



def wire_grid_m(width_m: float, height_m: float) -> float:
    """The power-of-two grid (m) positions are put on before they go out as float32 (LOCAL_POSITION_NED): every
    multiple of it within 4 x the battlefield's larger side is exact in float32, so a position and its copy in a
    frame whose origin is on the same grid (a vehicle's own EKF origin) carry the same value. 2^-14 m (0.06 mm) for
    the 500 m battlefield, where float32 itself has 0.03 mm steps near the far edge."""
    return 2.0 ** (math.ceil(math.log2(2.0 * max(width_m, height_m))) - 24)


def snap_to_grid(x, grid_m: float):
    """x (m) rounded to the nearest multiple of grid_m (half to even)."""
    return np.round(np.asarray(x, dtype=np.float64) / grid_m) * grid_m


def origin_offset_enu(origin_deg: tuple[float, float], corner_deg: tuple[float, float], grid_m: float):
    """[2] ENU position (m, on the wire grid) of a vehicle's EKF origin in the battlefield frame whose south-west
    corner is corner_deg. A vehicle's local frame is the battlefield frame moved there: local = world - offset
    (the curvature between the two is left out: < 0.1 m for origins within 500 m of each other)."""
    return snap_to_grid(geodetic_to_enu(origin_deg[0], origin_deg[1], *corner_deg), grid_m)

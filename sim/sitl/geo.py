"""The fixed geodetic origin that maps the ENU world to latitude/longitude, and wire encodings of positions.

The world's ENU origin (x = 0 east, y = 0 north: the battlefield's south-west corner) sits at `Origin`.
LOCAL_POSITION_NED is relative to the same point (ArduPilot's EKF origin), so local NED = (y, x) of the world.
All conversions go through `sim.frames`.
"""

from __future__ import annotations

from dataclasses import dataclass

from sim import frames

DEG_E7 = 1e7


@dataclass(frozen=True)
class Origin:
    lat_deg: float = -35.363261    # ArduPilot SITL's default home (CMAC, Canberra); project choice
    lon_deg: float = 149.165230
    alt_msl_m: float = 584.0

    def to_geodetic(self, pos_enu_m) -> tuple[float, float]:
        """ENU metres -> (lat deg, lon deg)."""
        lat, lon = frames.enu_to_geodetic(pos_enu_m, self.lat_deg, self.lon_deg)
        return float(lat), float(lon)

    def to_enu(self, lat_deg: float, lon_deg: float):
        """(lat deg, lon deg) -> [2] ENU metres."""
        return frames.geodetic_to_enu(lat_deg, lon_deg, self.lat_deg, self.lon_deg)

    def to_deg_e7(self, pos_enu_m) -> tuple[int, int]:
        """ENU metres -> (lat, lon) as MAVLink int32 degrees * 1e7, rounded to nearest (error <= 0.5e-7 deg)."""
        lat, lon = self.to_geodetic(pos_enu_m)
        return int(round(lat * DEG_E7)), int(round(lon * DEG_E7))

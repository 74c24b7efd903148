"""Where each vehicle is in the one battlefield frame: from its own EKF origin, or from its GPS position.

The battlefield frame is ENU metres from its south-west corner (`battlefield_deg`, lat/lon). A vehicle reports
LOCAL_POSITION_NED around its EKF origin (GPS_GLOBAL_ORIGIN). A real autopilot sets that origin at its own first
GPS fix, so the vehicles of a real swarm report different origins; the SITL does so with `--per-vehicle-origin`.

| source            | when                                              | position from                          |
|-------------------|---------------------------------------------------|----------------------------------------|
| `shared origin`   | its EKF origin is the battlefield corner          | LOCAL_POSITION_NED as it is            |
| `own origin`      | it reports another EKF origin                     | LOCAL_POSITION_NED + the origin's      |
|                   |                                                   | place (`sim.frames.origin_offset_enu`) |
| `global position` | it reports no GPS_GLOBAL_ORIGIN                   | GLOBAL_POSITION_INT (1e-7 deg, ~1 cm;  |
|                   |                                                   | velocity in cm/s)                      |

Velocities (m/s NED) are physical and taken as they are in every case; only positions depend on the origin. The
offset is on the wire grid (`sim.frames.wire_grid_m`) on which the SITL puts its positions, so a vehicle flown
with its own origin is placed bit for bit where it is placed with the shared one (`swarm demo --per-vehicle-origin`
flies the same episode). A local frame is taken as the battlefield frame moved to the origin: the earth's curvature
between two origins is left out (< 0.1 m for origins within 500 m of each other; a real swarm's take-off points).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from bridge.errors import BridgeError
from sim import frames

SAME_ORIGIN_DEG = 1e-7        # origins this close are one (GPS_GLOBAL_ORIGIN's resolution)


class Source(enum.Enum):
    SHARED_ORIGIN = "shared origin"
    OWN_ORIGIN = "own origin"
    GLOBAL_POSITION = "global position"


@dataclass(frozen=True)
class Placement:
    """How one vehicle's position telemetry becomes battlefield NED metres."""

    source: Source
    battlefield_deg: tuple[float, float]
    ekf_origin_deg: tuple[float, float] | None = None
    offset_enu_m: tuple[float, float] = (0.0, 0.0)     # the EKF origin in the battlefield frame (own origin)

    def local_to_battlefield_ned(self, north_m: float, east_m: float) -> tuple[float, float]:
        """(north, east) m around the vehicle's EKF origin -> (north, east) m in the battlefield frame."""
        if self.source is Source.SHARED_ORIGIN:
            return north_m, east_m
        if self.source is not Source.OWN_ORIGIN:
            raise ValueError(f"{self.source.value}: the vehicle has no local frame the bridge knows")
        return north_m + self.offset_enu_m[1], east_m + self.offset_enu_m[0]

    def global_to_battlefield_ned(self, lat_e7: int, lon_e7: int) -> tuple[float, float]:
        """GLOBAL_POSITION_INT's lat/lon (deg * 1e7) -> (north, east) m in the battlefield frame."""
        east, north = frames.geodetic_to_enu(lat_e7 / 1e7, lon_e7 / 1e7, *self.battlefield_deg)
        return float(north), float(east)

    def describe(self) -> str:
        if self.source is Source.SHARED_ORIGIN:
            return "position from LOCAL_POSITION_NED (its EKF origin is the battlefield's corner)"
        if self.source is Source.OWN_ORIGIN:
            lat, lon = self.ekf_origin_deg
            return f"position from LOCAL_POSITION_NED around its own EKF origin ({lat:.7f}, {lon:.7f})"
        return "no GPS_GLOBAL_ORIGIN: position from GLOBAL_POSITION_INT (1e-7 deg, about 1 cm; velocity in cm/s)"


def _same(a: tuple[float, float], b: tuple[float, float]) -> bool:
    return abs(a[0] - b[0]) <= SAME_ORIGIN_DEG and abs(a[1] - b[1]) <= SAME_ORIGIN_DEG


def place_vehicles(origins: list[tuple[float, float] | None], names: list[str], wire_grid_m: float,
                   battlefield_deg: tuple[float, float] | None = None) -> tuple[tuple[float, float], list[Placement]]:
    """The battlefield corner and each vehicle's placement, from the EKF origins the vehicles report (None: no
    GPS_GLOBAL_ORIGIN) and the corner if the user gave one. Without one, the vehicles' common origin is the corner
    (the SITL's default, and a swarm whose origins were set to one point); BridgeError when they differ or none
    reports one, saying what to pass."""
    reported = [o for o in origins if o is not None]
    if battlefield_deg is None:
        if not reported:
            raise BridgeError("no vehicle reports GPS_GLOBAL_ORIGIN and no battlefield origin was given: the bridge "
                              "needs the battlefield's south-west corner to place the fence, the PA and the enemy "
                              "(pass --battlefield-origin LAT LON)")
        first = reported[0]
        if not all(_same(o, first) for o in reported):
            listed = ", ".join(f"{n} ({o[0]:.7f}, {o[1]:.7f})" for n, o in zip(names, origins) if o is not None)
            raise BridgeError(f"the vehicles report different EKF origins ({listed}): each can be placed from its "
                              f"own, but the bridge needs the battlefield's south-west corner to do so (pass "
                              f"--battlefield-origin LAT LON)")
        battlefield_deg = first
    battlefield_deg = (float(battlefield_deg[0]), float(battlefield_deg[1]))
    placements = []
    for origin in origins:
        if origin is None:
            placements.append(Placement(Source.GLOBAL_POSITION, battlefield_deg))
        elif _same(origin, battlefield_deg):
            placements.append(Placement(Source.SHARED_ORIGIN, battlefield_deg, tuple(origin)))
        else:
            east, north = frames.origin_offset_enu(origin, battlefield_deg, wire_grid_m)
            placements.append(Placement(Source.OWN_ORIGIN, battlefield_deg, tuple(origin), (float(east), float(north))))
    return battlefield_deg, placements

"""The enemy's track, from ADSB_VEHICLE (lat/lon in 1e-7 deg, heading in centidegrees, speed in cm/s) and, where
the vehicle offers them, OBSTACLE_DISTANCE_3D in float local NED (about 1e-5 m at 500 m instead of about 1 cm)
and FOLLOW_TARGET's float velocity (m/s NED, for speed and course where ADSB_VEHICLE has cm/s and 0.01 deg); the
float velocity is used with the float position of the same instant only.
Every vehicle's link carries the same track; the newest report wins. The float track is in the reporting
vehicle's local frame: it is moved into the battlefield frame with that vehicle's `Placement` (and not taken from
a vehicle without a known EKF origin). Converted to ENU with `sim.frames` only."""

from __future__ import annotations

import math
from dataclasses import dataclass

from bridge.placement import Placement, Source
from sim import frames


@dataclass(frozen=True)
class EnemyEstimate:
    pos_enu_m: tuple[float, float]
    speed_m_s: float
    heading_enu_rad: float


class EnemyTrack:
    def __init__(self, icao: int | None = None):
        self.icao = icao                   # None: follow the first ADSB_VEHICLE seen
        self.adsb = None
        self.adsb_wall_s = -math.inf
        self.local = None                  # latest OBSTACLE_DISTANCE_3D of the enemy
        self.local_wall_s = -math.inf
        self.placements: dict[int, Placement] = {}   # by system id, once the bridge has placed the vehicles
        self.follow: dict[int, object] = {}           # latest FOLLOW_TARGET of the enemy, by reporting system id

    def update(self, msg, wall_s: float) -> None:
        kind = msg.get_type()
        if kind == "ADSB_VEHICLE":
            if self.icao is None:
                self.icao = int(msg.ICAO_address)
            if int(msg.ICAO_address) == self.icao:
                self.adsb, self.adsb_wall_s = msg, wall_s
        elif kind == "OBSTACLE_DISTANCE_3D" and self.icao is not None and int(msg.obstacle_id) == self.icao & 0xFFFF:
            if not (math.isfinite(msg.x) and math.isfinite(msg.y)):
                return  # a NaN track would reach the policy; keep the last good one
            placement = self.placements.get(msg.get_srcSystem())
            if placement is not None and placement.source is Source.GLOBAL_POSITION:
                return  # in a local frame whose origin the vehicle never told
            if self.local is None or msg.time_boot_ms >= self.local.time_boot_ms:
                self.local, self.local_wall_s = msg, wall_s
        elif kind == "FOLLOW_TARGET" and self.icao is not None and int(msg.custom_state) == self.icao:
            vel = msg.vel[:2]
            if msg.est_capabilities & 0b010 and all(math.isfinite(x) for x in vel):
                self.follow[msg.get_srcSystem()] = msg

    @property
    def local_time_ms(self) -> int | None:
        return None if self.local is None else int(self.local.time_boot_ms)

    def age_s(self, wall_s: float) -> float:
        return wall_s - max(self.adsb_wall_s, self.local_wall_s)

    def estimate(self, origin_deg: tuple[float, float], local_fresh_s: float = 1.0,
                 wall_s: float | None = None) -> EnemyEstimate | None:
        if self.adsb is None and self.local is None:
            return None
        use_local = self.local is not None and (wall_s is None or wall_s - self.local_wall_s <= local_fresh_s)
        if use_local:
            north, east = float(self.local.x), float(self.local.y)
            placement = self.placements.get(self.local.get_srcSystem())
            if placement is not None:
                north, east = placement.local_to_battlefield_ned(north, east)
            pos = frames.ned_to_enu((north, east))
        else:
            pos = frames.geodetic_to_enu(self.adsb.lat / 1e7, self.adsb.lon / 1e7, *origin_deg)
        speed, heading = 0.0, 0.0
        follow = self.follow.get(self.local.get_srcSystem()) if use_local else None
        if follow is not None and int(follow.timestamp) == int(self.local.time_boot_ms):
            north, east = float(follow.vel[0]), float(follow.vel[1])
            speed = math.hypot(north, east)
            heading = math.atan2(north, east) if speed > 0 else 0.0        # ENU: counter-clockwise from east
        elif self.adsb is not None:
            speed = self.adsb.hor_velocity / 100.0
            heading = float(frames.yaw_ned_to_heading_enu(math.radians(self.adsb.heading / 100.0)))
        return EnemyEstimate((float(pos[0]), float(pos[1])), speed, heading)


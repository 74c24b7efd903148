"""One vehicle as the bridge sees it: identity, mode, arming, health and the latest telemetry, from its messages.

A vehicle that reports a wind estimate (ArduPilot's WIND, PX4's WIND_COV) is flown in the air mass: a sample's
`flown` kinematics are its air velocity, and the setpoints add the wind back (`bridge.setpoints`).

Samples keep the vehicle's own time (time_boot_ms) so a lockstep tick can require every vehicle at the same
instant. EXTENDED_SYS_STATE carries no time: it is stamped with the latest time seen on the link (it follows
the LOCAL_POSITION_NED and ATTITUDE of the same instant). Replies to requests (COMMAND_ACK, mission, parameter,
origin) are queued in `replies` for whoever waits on them.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np

from bridge.autopilot import Autopilot
from bridge.placement import Placement, Source
from bridge.wire import AUTOPILOT_COMPID, mavlink as M, text_field
from sim import frames
from sim.air import air_frame

REPLY_TYPES = frozenset({"COMMAND_ACK", "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ACK", "PARAM_VALUE",
                         "GPS_GLOBAL_ORIGIN", "HOME_POSITION", "AUTOPILOT_VERSION"})
DOWN_STATES = {M.MAV_STATE_FLIGHT_TERMINATION: "FLIGHT_TERMINATION", M.MAV_STATE_EMERGENCY: "EMERGENCY"}


@dataclass
class Sample:
    """A vehicle's state at one instant, ENU-ready: NED position (m), NED velocity (m/s), NED yaw (rad)."""

    time_ms: int
    pos_ned_m: tuple[float, float]
    vel_ned_m_s: tuple[float, float]
    yaw_ned_rad: float
    wind_enu_m_s: tuple[float, float] | None = None   # the vehicle's wind estimate (WIND / WIND_COV), None: none

    @property
    def speed_m_s(self) -> float:
        return math.hypot(*self.vel_ned_m_s)

    @property
    def heading_enu_rad(self) -> float:
        """The heading eq. 2's point mass has: the course over the ground where it moves (a real vehicle in a
        wind points its nose off its track), the yaw where it barely moves (a course from noise means nothing)."""
        if self.speed_m_s > COURSE_MIN_SPEED_M_S:
            return math.atan2(self.vel_ned_m_s[0], self.vel_ned_m_s[1])     # ENU: atan2(north, east)
        return float(frames.yaw_ned_to_heading_enu(self.yaw_ned_rad))


    @property
    def windy(self) -> bool:
        return self.wind_enu_m_s is not None and self.wind_enu_m_s != (0.0, 0.0)

    def flown(self) -> tuple[float, float]:
        """(speed m/s, heading rad ENU) of eq. 2's point mass: in the air mass where the vehicle reports a wind
        (`sim.air.air_frame` of the ground velocity), so that the policy flies the still-air game it was trained
        on; over the ground (speed and `heading_enu_rad`) in still air or without an estimate."""
        if not self.windy:
            return self.speed_m_s, self.heading_enu_rad
        speed, heading = air_frame(np.float64(self.speed_m_s), np.float64(self.heading_enu_rad),
                                   np.asarray(self.wind_enu_m_s, dtype=np.float64))
        return float(speed), float(heading)


COURSE_MIN_SPEED_M_S = 0.1   # slower than this, a sample's heading is its yaw

_STATE_FIELDS = {"LOCAL_POSITION_NED": ("x", "y", "vx", "vy"), "ATTITUDE": ("yaw",), "WIND": ("direction", "speed"),
                 "WIND_COV": ("wind_x", "wind_y")}


def wind_enu(msg) -> tuple[float, float]:
    """The air mass's velocity (ENU m/s) from ArduPilot's WIND (the direction it comes FROM, deg clockwise from
    north) or PX4's WIND_COV (its velocity, NED)."""
    if msg.get_type() == "WIND_COV":
        return float(msg.wind_y), float(msg.wind_x)
    to = math.radians(msg.direction) + math.pi
    return float(msg.speed * math.sin(to)), float(msg.speed * math.cos(to))


def _finite(msg, fields: tuple[str, ...]) -> bool:
    return all(math.isfinite(getattr(msg, name)) for name in fields)


SILENCE_REASON = "no HEARTBEAT"   # the one loss a vehicle comes back from (its link went quiet, then spoke again)


class VehicleState:
    def __init__(self, slot: int, url: str):
        self.slot, self.url = slot, url
        self.sysid: int | None = None
        self.autopilot: Autopilot | None = None
        self.heartbeat = None
        self.heartbeat_wall_s = -math.inf
        self.armed = False
        self.in_air = False
        self.landed_state = M.MAV_LANDED_STATE_UNDEFINED
        self.landed_time_ms = -1
        self.lpn = None                   # latest LOCAL_POSITION_NED
        self.gpi = None                   # latest GLOBAL_POSITION_INT (the position of a vehicle without origin)
        self.placement: Placement | None = None   # how its position enters the battlefield frame (set in setup;
                                                  # None: LOCAL_POSITION_NED as it is)
        self.att = None                   # latest ATTITUDE
        self.wind: tuple[float, float] | None = None   # latest wind estimate, ENU m/s (WIND or WIND_COV)
        self.link_time_ms = -1
        self.replies: collections.deque = collections.deque(maxlen=512)
        self.texts: list[str] = []
        self.ignored = 0                  # messages of other systems or components on this link
        self.refused = 0                  # state messages with NaN or infinite fields, not taken
        self.lost: str | None = None      # why the bridge no longer flies it
        self.lost_to_silence = False      # lost only because its HEARTBEATs stopped: it may come back
        self.rejoin_mode_wall_s = -math.inf   # last time the bridge asked a rejoined vehicle for GUIDED / OFFBOARD
        self.controlled = False           # the bridge switched it to GUIDED / OFFBOARD
        self.was_in_air = False
        self.was_armed = False            # a HEARTBEAT has shown it armed

    @property
    def name(self) -> str:
        return f"vehicle {self.sysid}" if self.sysid is not None else f"vehicle at {self.url}"

    @property
    def active(self) -> bool:
        return self.lost is None and self.sysid is not None

    @property
    def custom_mode(self) -> int:
        return int(self.heartbeat.custom_mode) if self.heartbeat is not None else -1

    def mode_name(self) -> str:
        if self.heartbeat is None or self.autopilot is None:
            return "?"
        return self.autopilot.mode_name(self.custom_mode)

    @property
    def _from_global(self) -> bool:
        return self.placement is not None and self.placement.source is Source.GLOBAL_POSITION

    def _position_msg(self):
        return self.gpi if self._from_global else self.lpn

    def sample(self) -> Sample | None:
        """The latest state in the battlefield frame (NED), placed as `placement` says."""
        pos, att = self._position_msg(), self.att
        if pos is None or att is None:
            return None
        if self._from_global:
            return Sample(int(pos.time_boot_ms), self.placement.global_to_battlefield_ned(pos.lat, pos.lon),
                          (pos.vx / 100.0, pos.vy / 100.0), float(att.yaw), self.wind)
        north, east = float(pos.x), float(pos.y)
        if self.placement is not None:
            north, east = self.placement.local_to_battlefield_ned(north, east)
        return Sample(int(pos.time_boot_ms), (north, east), (float(pos.vx), float(pos.vy)), float(att.yaw), self.wind)

    def sample_time_ms(self) -> int | None:
        """The instant of a complete sample (position and attitude of the same time), else None."""
        pos = self._position_msg()
        if pos is None or self.att is None or pos.time_boot_ms != self.att.time_boot_ms:
            return None
        return int(pos.time_boot_ms)

    def handle(self, msg, wall_s: float) -> list[tuple[str, str]]:
        """Update from one message; returns link events [(kind, detail)] it caused."""
        src, comp = msg.get_srcSystem(), msg.get_srcComponent()
        kind = msg.get_type()
        if self.sysid is None:
            if kind != "HEARTBEAT" or comp != AUTOPILOT_COMPID or msg.type == M.MAV_TYPE_GCS:
                self.ignored += 1
                return []
            self.sysid = src
        if src != self.sysid or comp != AUTOPILOT_COMPID:
            self.ignored += 1
            return []
        if kind == "HEARTBEAT":
            return self._on_heartbeat(msg, wall_s)
        if kind in _STATE_FIELDS and not _finite(msg, _STATE_FIELDS[kind]):
            # A NaN or infinite state would reach the policy; keep the last good sample instead.
            self.refused += 1
            return [("other", f"refused {kind} with a non-finite field")] if self.refused == 1 else []
        if kind == "LOCAL_POSITION_NED":
            self.lpn = msg
            self.link_time_ms = max(self.link_time_ms, int(msg.time_boot_ms))
        elif kind == "GLOBAL_POSITION_INT":
            self.gpi = msg
            self.link_time_ms = max(self.link_time_ms, int(msg.time_boot_ms))
        elif kind == "ATTITUDE":
            self.att = msg
            self.link_time_ms = max(self.link_time_ms, int(msg.time_boot_ms))
        elif kind in ("WIND", "WIND_COV"):
            self.wind = wind_enu(msg)
        elif kind == "EXTENDED_SYS_STATE":
            self.landed_state, self.landed_time_ms = int(msg.landed_state), self.link_time_ms
            if self.landed_state == M.MAV_LANDED_STATE_IN_AIR:
                self.in_air = self.was_in_air = True
            elif self.landed_state == M.MAV_LANDED_STATE_ON_GROUND:
                self.in_air = False
        elif kind == "STATUSTEXT":
            text = text_field(msg.text)
            self.texts.append(text)
            return [("failsafe" if "failsafe" in text.lower() else "other", text)]
        elif kind in REPLY_TYPES:
            self.replies.append(msg)
        return []

    def _on_heartbeat(self, msg, wall_s: float) -> list[tuple[str, str]]:
        events = []
        first = self.heartbeat is None
        old_mode = self.mode_name()
        self.heartbeat, self.heartbeat_wall_s = msg, wall_s
        armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        if first:
            events.append(("connected", f"{self.url}, autopilot {msg.autopilot}, type {msg.type}"))
        elif armed != self.armed:
            events.append(("armed" if armed else "disarmed", ""))
        self.armed = armed
        self.was_armed |= armed
        if not first and self.autopilot is not None and self.mode_name() != old_mode:
            events.append(("mode_change", f"{old_mode} -> {self.mode_name()}"))
        return events

    def back_from_silence(self, wall_s: float, heartbeat_timeout_s: float) -> bool:
        """Lost only to silence, and now heard again with nothing else wrong: armed, flying, not terminated."""
        return (self.lost is not None and self.lost_to_silence and self.armed
                and self.down_reason(wall_s, heartbeat_timeout_s) is None)

    def down_reason(self, wall_s: float, heartbeat_timeout_s: float) -> str | None:
        """Why this vehicle is out of the swarm now, or None while it flies."""
        if self.heartbeat is not None and wall_s - self.heartbeat_wall_s > heartbeat_timeout_s:
            return f"{SILENCE_REASON} for {wall_s - self.heartbeat_wall_s:.1f} s"
        if self.heartbeat is not None and self.heartbeat.system_status in DOWN_STATES:
            return f"reports {DOWN_STATES[self.heartbeat.system_status]}"
        if self.controlled and self.was_armed and not self.armed:
            return "disarmed in flight"
        if self.was_in_air and self.landed_state == M.MAV_LANDED_STATE_ON_GROUND:
            return "on the ground (crashed or landed)"
        return None

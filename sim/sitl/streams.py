"""Which telemetry a link receives and when: per-link message intervals on the simulated clock.

Like a real ArduPilot, a link streams nothing but HEARTBEAT until asked. REQUEST_DATA_STREAM switches ArduPilot's
stream groups (below) to a rate; MAV_CMD_SET_MESSAGE_INTERVAL sets one message (interval 0: back to its
default, -1: off). Due times sit on a grid of the interval (t = k * interval), so messages of the same rate leave
together and a late loop never sends a burst of catch-up copies: it counts a missed deadline instead.
"""

from __future__ import annotations

from sim.sitl.wire import mavlink

M = mavlink
STREAM_GROUPS: dict[int, tuple[int, ...]] = {
    M.MAV_DATA_STREAM_EXTENDED_STATUS: (M.MAVLINK_MSG_ID_SYS_STATUS, M.MAVLINK_MSG_ID_GPS_RAW_INT,
                                        M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE),
    M.MAV_DATA_STREAM_POSITION: (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED),
    M.MAV_DATA_STREAM_EXTRA1: (M.MAVLINK_MSG_ID_ATTITUDE,),
    M.MAV_DATA_STREAM_EXTRA2: (M.MAVLINK_MSG_ID_VFR_HUD,),
    M.MAV_DATA_STREAM_EXTRA3: (M.MAVLINK_MSG_ID_SYSTEM_TIME, M.MAVLINK_MSG_ID_WIND),
    M.MAV_DATA_STREAM_RAW_SENSORS: (),
    M.MAV_DATA_STREAM_RC_CHANNELS: (),
    M.MAV_DATA_STREAM_RAW_CONTROLLER: (),
}
ALL_STREAMED = tuple(sorted({m for group in STREAM_GROUPS.values() for m in group}))


def group_messages(stream_id: int) -> tuple[int, ...] | None:
    """Message ids of an ArduPilot stream group (MAV_DATA_STREAM_ALL: every one); None if unknown."""
    if stream_id == M.MAV_DATA_STREAM_ALL:
        return ALL_STREAMED
    return STREAM_GROUPS.get(stream_id)


class StreamTable:
    """Message intervals (integer microseconds of simulated time) for one link."""

    def __init__(self) -> None:
        self._default_us: dict[int, int] = {}   # e.g. ADSB_VEHICLE from the ADSB_RATE parameter
        self._override_us: dict[int, int] = {}  # -1 is off
        self._next_due_us: dict[int, int] = {}
        self.missed = 0                          # deadlines passed over without a send
        self.min_interval_us = 0                 # > 0: no stream faster than this (a slow telemetry link)
        self._ids: list[int] = []

    def _refresh_ids(self) -> None:
        self._ids = sorted(set(self._default_us) | set(self._override_us))

    def interval_us(self, msg_id: int) -> int:
        """Current interval, or -1 when the message is not streamed."""
        value = self._override_us.get(msg_id, self._default_us.get(msg_id, -1))
        return max(value, self.min_interval_us) if value > 0 else -1

    def set_default(self, msg_id: int, interval_us: int) -> None:
        self._default_us[msg_id] = int(interval_us) if interval_us > 0 else -1
        self._refresh_ids()

    def set_interval(self, msg_id: int, interval_us: int) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL semantics: > 0 the interval, 0 the default, -1 off."""
        if interval_us == 0:
            self._override_us.pop(msg_id, None)
        else:
            self._override_us[msg_id] = int(interval_us) if interval_us > 0 else -1
        self._next_due_us.pop(msg_id, None)
        self._refresh_ids()

    def set_rate_hz(self, msg_id: int, rate_hz: float) -> None:
        self.set_interval(msg_id, int(round(1e6 / rate_hz)) if rate_hz > 0 else -1)

    def due(self, now_us: int) -> list[int]:
        """Message ids due at now_us (in id order); schedules each one's next send on its grid."""
        out = []
        for msg_id in self._ids:
            interval = self.interval_us(msg_id)
            if interval <= 0:
                continue
            due = self._next_due_us.get(msg_id)
            if due is None or now_us >= due:
                if due is not None:
                    self.missed += max(0, (now_us - due) // interval)
                out.append(msg_id)
                self._next_due_us[msg_id] = (now_us // interval + 1) * interval
        return out

    def next_due_us(self) -> int | None:
        """Earliest scheduled send, or None if nothing is streamed (or something is due now)."""
        best = None
        for msg_id in self._ids:
            if self.interval_us(msg_id) <= 0:
                continue
            due = self._next_due_us.get(msg_id, 0)
            best = due if best is None or due < best else best
        return best

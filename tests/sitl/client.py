"""A small MAVLink client for the SITL tests: pymavlink framing over a real TCP socket, waits on conditions."""

from __future__ import annotations

import os
import socket
import time

os.environ.setdefault("MAVLINK20", "1")

from sim.sitl.wire import mavlink, new_codec  # noqa: E402

M = mavlink
# Periodic messages: reading one also drops older unread ones of every kind before it (they are stale).
STREAMED = {"HEARTBEAT", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "ATTITUDE", "VFR_HUD", "SYS_STATUS",
            "GPS_RAW_INT", "EXTENDED_SYS_STATE", "SYSTEM_TIME", "ADSB_VEHICLE"}


class Client:
    """One TCP connection to one vehicle, as a ground station (sysid 255, compid 190)."""

    def __init__(self, endpoint: str, sysid: int = 255, compid: int = 190, timeout_s: float = 5.0):
        _, host, port = endpoint.split(":")
        self.sock = socket.create_connection((host, int(port)), timeout=timeout_s)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.codec = new_codec(sysid, compid)
        self.target = None
        self.pending: list = []
        self.latest: dict[str, object] = {}
        self.texts: list[str] = []

    def send(self, msg) -> None:
        self.sock.sendall(msg.pack(self.codec))

    def send_raw(self, data: bytes) -> None:
        self.sock.sendall(data)

    def _pump(self, timeout_s: float) -> None:
        self.sock.settimeout(timeout_s)
        try:
            data = self.sock.recv(65536)
        except socket.timeout:
            return
        if not data:
            raise ConnectionError("SITL closed the connection")
        for msg in self.codec.parse_buffer(data) or ():
            if msg.get_type() == "BAD_DATA":
                continue
            self.latest[msg.get_type()] = msg
            if msg.get_type() == "STATUSTEXT":
                self.texts.append(msg.text if isinstance(msg.text, str) else msg.text.decode())
            self.pending.append(msg)
        del self.pending[:-4000]

    def recv(self, type_: str | tuple[str, ...], cond=None, timeout_s: float = 5.0):
        """The oldest unread message of that type (meeting cond); other messages stay unread."""
        types = (type_,) if isinstance(type_, str) else type_
        deadline = time.monotonic() + timeout_s
        while True:
            for k, msg in enumerate(self.pending):
                if msg.get_type() in types and (cond is None or cond(msg)):
                    if msg.get_type() in STREAMED:
                        del self.pending[:k + 1]
                    else:
                        del self.pending[k]
                    return msg
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"no {types} within {timeout_s} s")
            self._pump(min(left, 0.2))

    def drain(self) -> None:
        """Read what has arrived (keeps `latest`), discarding the queue."""
        self._pump(0.05)
        self.pending.clear()

    def command(self, command: int, *params: float, sysid: int = 1) -> int:
        p = list(params) + [0.0] * (7 - len(params))
        self.send(M.MAVLink_command_long_message(sysid, 1, command, 0, *p))
        return self.recv("COMMAND_ACK", lambda m: m.command == command).result

    def arm(self, sysid: int = 1) -> int:
        return self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, sysid=sysid)

    def set_mode_guided(self, sysid: int = 1) -> int:
        return self.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, sysid=sysid)

    def interval(self, msg_id: int, hz: float, sysid: int = 1) -> int:
        return self.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz, sysid=sysid)

    def velocity_yaw(self, sysid: int, vn: float, ve: float, yaw: float, frame: int = M.MAV_FRAME_LOCAL_NED) -> None:
        self.send(M.MAVLink_set_position_target_local_ned_message(
            0, sysid, 1, frame, 0x09C7, 0, 0, 0, vn, ve, 0, 0, 0, 0, yaw, 0))

    def close(self) -> None:
        self.sock.close()

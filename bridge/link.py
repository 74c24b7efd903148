"""One vehicle connection from a pymavlink connection string: raw frames in and out, decoded with our codec.

`tcp:HOST:PORT` is a non-blocking socket of our own (so a closed peer is a closed link, not a reconnect loop);
`udpin:`, `udpout:`, `udp:` and serial devices (`/dev/ttyACM0,57600`) are opened by pymavlink's `mavutil`.
Every frame read or written can be handed to a tap (the run log) as the exact bytes on the wire: one call a read
(its good frames, in order) and one a frame sent.
"""

from __future__ import annotations

import collections
import socket
import time
from typing import Callable

from bridge.errors import LinkError
from bridge.wire import new_codec

READ_BYTES = 65536
Tap = Callable[[list, str, int], None]       # ([frame, ...], "from_vehicle" | "to_vehicle", wall time ns)


class Link:
    def __init__(self, url: str, sock: socket.socket | None = None, mavfile=None):
        self.url = url
        self._sock, self._mavfile = sock, mavfile
        self.codec = new_codec()
        self.closed = False
        self.close_reason = ""
        self.tap: Tap | None = None
        self._out = bytearray()
        self.counters: collections.Counter[str] = collections.Counter()

    @classmethod
    def open(cls, url: str, timeout_s: float = 5.0) -> "Link":
        """Open `url`; LinkError with the reason when it cannot be opened."""
        if url.startswith("tcp:"):
            host, _, port = url[4:].rpartition(":")
            try:
                sock = socket.create_connection((host, int(port)), timeout=timeout_s)
            except ValueError:
                raise LinkError(f"{url}: expected tcp:HOST:PORT") from None
            except OSError as err:
                raise LinkError(f"{url}: cannot connect ({err.strerror or err}); is the vehicle or SITL "
                                f"listening there?") from None
            sock.setblocking(False)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            return cls(url, sock=sock)
        from pymavlink import mavutil

        device, baud = url, 57600
        if "," in url and not url.startswith(("udp", "tcp")):
            device, _, rate = url.partition(",")
            baud = int(rate)
        try:
            conn = mavutil.mavlink_connection(device, baud=baud, source_system=255, source_component=191,
                                              autoreconnect=False)
        except Exception as err:  # noqa: BLE001 - pymavlink raises many kinds for a bad string or device
            raise LinkError(f"{url}: cannot open ({err})") from None
        return cls(url, mavfile=conn)

    def enable_signing(self, key: bytes, link_id: int) -> None:
        """Sign every frame sent from now on; count unsigned frames received, refuse wrongly signed ones
        (`bridge.signing`)."""
        from bridge.signing import SigningCodec

        self.codec = SigningCodec(key, link_id, self.counters)

    def fileno(self) -> int:
        return self._sock.fileno() if self._sock is not None else self._mavfile.fd

    def read(self) -> list:
        """Messages that have arrived (bad frames counted and dropped); closes the link on EOF or error."""
        if self.closed:
            return []
        try:
            data = self._sock.recv(READ_BYTES) if self._sock is not None else self._mavfile.recv(READ_BYTES)
        except (BlockingIOError, InterruptedError):
            return []
        except OSError as err:
            self._close(f"read error: {err.strerror or err}")
            return []
        if not data:
            if self._sock is not None:
                self._close("connection closed by the vehicle")
            return []
        return self.decode(data, time.time_ns())

    def decode(self, data: bytes, now_ns: int) -> list:
        """The messages in `data` (bytes as read from the link at now_ns), through this link's codec; bad frames
        counted and dropped, good ones handed to the tap in one call (each frame's bytes as parsed: the frame as on
        the wire). `bridge.replay_check` feeds recorded bytes here."""
        good = []
        for msg in self.codec.parse_buffer(data) or ():
            if msg.get_type() == "BAD_DATA":
                self.counters["bad_frame"] += 1
                continue
            good.append(msg)
        if good:
            self.counters["rx"] += len(good)
            if self.tap is not None:
                self.tap([msg.get_msgbuf() for msg in good], "from_vehicle", now_ns)
        return good

    def send(self, msg) -> None:
        if self.closed:
            return
        data = msg.pack(self.codec)
        if self.tap is not None:
            self.tap([data], "to_vehicle", time.time_ns())
        self.counters["tx"] += 1
        if self._sock is None:
            try:
                self._mavfile.write(data)
            except OSError as err:
                self._close(f"write error: {err.strerror or err}")
            return
        self._out += data
        self.flush()

    def flush(self) -> None:
        while self._out and not self.closed:
            try:
                n = self._sock.send(self._out)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as err:
                self._close(f"write error: {err.strerror or err}")
                return
            del self._out[:n]

    def _close(self, reason: str) -> None:
        if not self.closed:
            self.closed, self.close_reason = True, reason
            self.close()

    def close(self) -> None:
        self.closed = True
        try:
            if self._sock is not None:
                self._sock.close()
            else:
                self._mavfile.close()
        except OSError:
            pass

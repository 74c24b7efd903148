"""One client connection of one vehicle: a socket, its MAVLink codec, its streams, its output buffer.

With a signing key (`sim.sitl.signing`) the codec signs what it sends and drops input that is not correctly
signed. `TcpLink` is an accepted TCP client (several per vehicle at once); `UdpLink` streams to a fixed address
(PX4 SITL's offboard convention) and takes commands from whoever sends to its port. Sockets are non-blocking;
the server's selector loop calls `read_ready` / `flush`. Nothing here raises on bad input: counters record it.
"""

from __future__ import annotations

import collections
import socket

from sim.mavlink.signing import is_signature_refusal, is_signed_frame
from sim.sitl.signing import VehicleSigning
from sim.sitl.streams import StreamTable
from sim.sitl.wire import is_bad_frame, is_unknown_message, new_codec

MAX_OUTPUT_BYTES = 4 << 20     # a client that stops reading loses messages beyond this, counted
READ_BYTES = 65536


class Link:
    """Base: codec, streams, counters and the output queue."""

    kind = "link"

    def __init__(self, sysid: int, sock: socket.socket, peer: str, signing: VehicleSigning | None = None):
        self.sock = sock
        self.peer = peer
        self.counters: collections.Counter[str] = collections.Counter()
        self.codec = new_codec(sysid) if signing is None else signing.codec(sysid, self.counters)
        self.streams = StreamTable()
        self.out = bytearray()
        self.closed = False
        self.write_registered = False   # the selector watches this socket for writability

    def decode(self, data: bytes) -> list:
        """Messages in `data`; bad frames, unknown ids and (with signing) frames not correctly signed are counted
        and dropped."""
        good = []
        for msg in self.codec.parse_buffer(data) or ():
            if is_signature_refusal(msg):
                if not is_signed_frame(msg.data):
                    self.counters["unsigned"] += 1      # the codec counted the signed ones by reason
            elif is_bad_frame(msg):
                self.counters["bad_frame"] += 1
            elif is_unknown_message(msg):
                self.counters["unknown_message"] += 1
            else:
                self.counters["rx"] += 1
                good.append(msg)
        return good

    def send(self, msg) -> None:
        if self.closed:
            return
        data = msg.pack(self.codec)
        if len(self.out) + len(data) > MAX_OUTPUT_BYTES:
            self.counters["tx_dropped"] += 1
            return
        self.out += data
        self.counters["tx"] += 1

    @property
    def wants_write(self) -> bool:
        return bool(self.out) and not self.closed

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            try:
                self.sock.close()
            except OSError:
                pass


class TcpLink(Link):
    kind = "tcp"

    def read_ready(self) -> list:
        """Read what is there; returns decoded messages (closes the link on EOF or error)."""
        try:
            data = self.sock.recv(READ_BYTES)
        except (BlockingIOError, InterruptedError):
            return []
        except OSError:
            self.close()
            return []
        if not data:
            self.close()
            return []
        return self.decode(data)

    def flush(self) -> None:
        while self.out and not self.closed:
            try:
                n = self.sock.send(self.out)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                self.close()
                return
            del self.out[:n]


class UdpLink(Link):
    kind = "udp"

    def __init__(self, sysid: int, sock: socket.socket, remote: tuple[str, int],
                 signing: VehicleSigning | None = None):
        super().__init__(sysid, sock, f"udp:{remote[0]}:{remote[1]}", signing)
        self.remote = remote
        self._datagrams: collections.deque[bytes] = collections.deque()

    def send(self, msg) -> None:
        if self.closed:
            return
        self._datagrams.append(msg.pack(self.codec))
        self.out = bytearray(b"x")  # marks pending output for the selector loop
        self.counters["tx"] += 1

    def read_ready(self) -> list:
        messages = []
        for _ in range(64):
            try:
                data, _addr = self.sock.recvfrom(READ_BYTES)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. ICMP port unreachable from an earlier send: nobody listens yet
                self.counters["udp_error"] += 1
                break
            messages += self.decode(data)
        return messages

    def flush(self) -> None:
        while self._datagrams and not self.closed:
            try:
                self.sock.sendto(self._datagrams[0], self.remote)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # nobody listening on the remote port: drop, like PX4 does
                self.counters["tx_unreachable"] += 1
            self._datagrams.popleft()
        self.out = bytearray()

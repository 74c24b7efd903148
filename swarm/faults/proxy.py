"""Link faults between a client (the bridge, a ground station) and SITL vehicles: a lossy, delaying, reordering
MAVLink relay over loopback TCP.

`FaultProxy(upstreams, LinkFaults(loss=0.1, delay_s=0.02, jitter_s=0.03))` listens on one free port per upstream
endpoint (`proxy.urls[i]` stands in for `upstreams[i]`). Every accepted client gets its own connection upstream.
Bytes are cut into whole MAVLink frames (signed frames stay intact) and each frame, in each direction, is dropped
with probability `loss`, else released after `delay_s` plus a uniform [0, jitter_s) extra; frames leave in the
order of their release times, so jitter larger than the gap between frames reorders them. A radio drops whole
frames, so this is what a lossy link looks like to MAVLink even though TCP itself never loses bytes. Bytes that
are not a frame are passed on at once. `cut(i)` closes endpoint i's connections (a link that vanishes);
`set_faults` changes the faults while running; `inject(index, msg)` (optional) adds bytes after each frame
from a vehicle (hostile telemetry for fuzzing the client). One thread, one selector, non-blocking sockets; a seed makes the
drops and delays reproducible for a given arrival order.
"""

from __future__ import annotations

import collections
import heapq
import random
import selectors
import socket
import threading
import time
from dataclasses import dataclass

from sim.sitl.wire import mavlink

TO_VEHICLE, FROM_VEHICLE = "to_vehicle", "from_vehicle"


@dataclass(frozen=True)
class LinkFaults:
    loss: float = 0.0          # probability that a frame is dropped, each direction
    delay_s: float = 0.0       # one-way delay of every frame
    jitter_s: float = 0.0      # extra uniform [0, jitter_s) delay per frame (reorders frames closer than this)
    to_vehicle: bool = True    # fault the client -> vehicle direction
    from_vehicle: bool = True  # fault the vehicle -> client direction

    def __post_init__(self) -> None:
        if not 0.0 <= self.loss <= 1.0 or self.delay_s < 0 or self.jitter_s < 0:
            raise ValueError(f"bad link faults {self}: loss in [0, 1], delays >= 0")


class _Side:
    """One socket of a session, with its parser (for frames read from it) and its output queue."""

    def __init__(self, sock: socket.socket):
        self.sock = sock
        self.codec = mavlink.MAVLink(None, 0, 0)
        self.codec.robust_parsing = True
        self.out = bytearray()
        self.writing = False


class _Session:
    def __init__(self, index: int, client: socket.socket, vehicle: socket.socket):
        self.index = index
        self.client, self.vehicle = _Side(client), _Side(vehicle)
        self.closed = False


class FaultProxy:
    def __init__(self, upstreams: list[str], faults: LinkFaults = LinkFaults(), seed: int = 0,
                 host: str = "127.0.0.1", inject=None):
        self.upstreams = [_address(u) for u in upstreams]
        self.inject = inject        # inject(index, msg) -> bytes sent to the client right after that vehicle frame
        self.faults = faults
        self.rng = random.Random(seed)
        self.counters: collections.Counter[str] = collections.Counter()
        self.selector = selectors.DefaultSelector()
        self.listeners: list[socket.socket] = []
        self.urls: list[str] = []
        self.sessions: list[_Session] = []
        self._queue: list[tuple[float, int, _Session, str, bytes]] = []   # (release wall s, order, ...)
        self._order = 0
        self._last_order: dict[int, dict[str, int]] = {}   # per session and direction: last order released
        self._cut: set[int] = set()                         # endpoints to cut (set by other threads)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self.selector.register(self._wake_r, selectors.EVENT_READ, ("wake", None, None))
        for i in range(len(upstreams)):
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            sock.bind((host, 0))
            sock.listen(8)
            sock.setblocking(False)
            self.listeners.append(sock)
            self.selector.register(sock, selectors.EVENT_READ, ("listen", i, None))
            self.urls.append(f"tcp:{host}:{sock.getsockname()[1]}")

    # -- control (any thread) -----------------------------------------------------------------------
    def start(self) -> "FaultProxy":
        self._thread = threading.Thread(target=self._run, name="fault-proxy", daemon=True)
        self._thread.start()
        return self

    def set_faults(self, faults: LinkFaults) -> None:
        self.faults = faults

    def cut(self, index: int) -> None:
        """Close every connection through endpoint `index` (both sides), as a link that vanishes."""
        with self._lock:
            self._cut.add(index)
        self._wake()

    def stop(self) -> None:
        self._stop.set()
        self._wake()
        if self._thread is not None:
            self._thread.join(5)
        else:                       # never started: the loop's clean-up has not run
            for sock in self.listeners:
                sock.close()
            self.selector.close()
            self._wake_r.close()
            self._wake_w.close()

    def __enter__(self) -> "FaultProxy":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def _wake(self) -> None:
        try:
            self._wake_w.send(b"x")
        except OSError:
            pass

    # -- the loop ---------------------------------------------------------------------------------
    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                timeout = 0.05
                if self._queue:
                    timeout = min(timeout, max(0.0, self._queue[0][0] - time.monotonic()))
                for key, mask in self.selector.select(timeout):
                    self._event(key, mask)
                self._release(time.monotonic())
                with self._lock:
                    cut, self._cut = self._cut, set()
                for s in [s for s in self.sessions if s.index in cut]:
                    self._close(s)
        finally:
            for s in list(self.sessions):
                self._close(s)
            for sock in self.listeners:
                sock.close()
            self.selector.close()
            self._wake_r.close()
            self._wake_w.close()

    def _event(self, key, mask) -> None:
        kind, a, b = key.data
        if kind == "wake":
            try:
                self._wake_r.recv(4096)
            except OSError:
                pass
        elif kind == "listen":
            self._accept(key.fileobj, a)
        else:
            session, side = a, b
            if mask & selectors.EVENT_WRITE:
                self._flush(session, side)
            if mask & selectors.EVENT_READ and not session.closed:
                self._read(session, side)

    def _accept(self, listener: socket.socket, index: int) -> None:
        try:
            client, _ = listener.accept()
        except (BlockingIOError, InterruptedError):
            return
        try:
            vehicle = socket.create_connection(self.upstreams[index], timeout=2)
        except OSError:
            self.counters["upstream_refused"] += 1
            client.close()
            return
        session = _Session(index, client, vehicle)
        for side in (session.client, session.vehicle):
            side.sock.setblocking(False)
            side.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.selector.register(side.sock, selectors.EVENT_READ, ("side", session, side))
        self.sessions.append(session)
        self.counters["sessions"] += 1

    def _read(self, session: _Session, side: _Side) -> None:
        try:
            data = side.sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data:
            self._close(session)
            return
        direction = TO_VEHICLE if side is session.client else FROM_VEHICLE
        faulted = self.faults.to_vehicle if direction == TO_VEHICLE else self.faults.from_vehicle
        now = time.monotonic()
        for msg in side.codec.parse_buffer(data) or ():
            frame = bytes(msg.get_msgbuf())
            if isinstance(msg, mavlink.MAVLink_bad_data):
                self._push(now, session, direction, frame)
                self.counters[f"{direction}_not_frames"] += 1
                continue
            self.counters[f"{direction}_frames"] += 1
            f = self.faults
            if faulted and f.loss and self.rng.random() < f.loss:
                self.counters[f"{direction}_dropped"] += 1
                continue
            delay = (f.delay_s + (self.rng.uniform(0.0, f.jitter_s) if f.jitter_s else 0.0)) if faulted else 0.0
            self._push(now + delay, session, direction, frame)
            if self.inject is not None and direction == FROM_VEHICLE:
                extra = self.inject(session.index, msg)
                if extra:
                    self.counters["from_vehicle_injected"] += 1
                    self._push(now + delay, session, direction, extra)

    def _push(self, release: float, session: _Session, direction: str, frame: bytes) -> None:
        self._order += 1
        heapq.heappush(self._queue, (release, self._order, session, direction, frame))

    def _release(self, now: float) -> None:
        touched = set()
        while self._queue and self._queue[0][0] <= now:
            _, order, session, direction, frame = heapq.heappop(self._queue)
            if session.closed:
                continue
            if order < self._last_order.get(id(session), {}).get(direction, 0):
                self.counters[f"{direction}_reordered"] += 1
            self._last_order.setdefault(id(session), {})[direction] = order
            side = session.vehicle if direction == TO_VEHICLE else session.client
            side.out += frame
            self.counters[f"{direction}_delivered"] += 1
            touched.add((session, side))
        for session, side in touched:
            self._flush(session, side)

    def _flush(self, session: _Session, side: _Side) -> None:
        while side.out and not session.closed:
            try:
                n = side.sock.send(side.out)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                self._close(session)
                return
            del side.out[:n]
        want = bool(side.out)
        if want != side.writing and not session.closed:
            side.writing = want
            events = selectors.EVENT_READ | (selectors.EVENT_WRITE if want else 0)
            self.selector.modify(side.sock, events, ("side", session, side))

    def _close(self, session: _Session) -> None:
        if session.closed:
            return
        session.closed = True
        for side in (session.client, session.vehicle):
            try:
                self.selector.unregister(side.sock)
            except (KeyError, ValueError):
                pass
            side.sock.close()
        self.sessions.remove(session)
        self._last_order.pop(id(session), None)
        self.counters["closed"] += 1


def _address(url: str) -> tuple[str, int]:
    kind, host, port = url.split(":")
    if kind != "tcp":
        raise ValueError(f"{url}: the fault proxy relays tcp:HOST:PORT endpoints")
    return host, int(port)

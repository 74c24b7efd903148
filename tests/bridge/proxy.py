"""A MAVLink TCP relay between the bridge and one SITL vehicle, to fault a link over real sockets: drop frames of
chosen message ids from the vehicle, or go silent (both ways) as a vehicle that vanishes."""

from __future__ import annotations

import selectors
import socket
import threading

from sim.sitl.wire import new_codec


class Proxy:
    def __init__(self, upstream: str, drop_ids: set[int] = frozenset()):
        _, host, port = upstream.split(":")
        self.upstream = (host, int(port))
        self.drop_ids = set(drop_ids)
        self.silent = False
        self.listener = socket.socket()
        self.listener.bind(("127.0.0.1", 0))
        self.listener.listen(1)
        self.url = f"tcp:127.0.0.1:{self.listener.getsockname()[1]}"
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        self.listener.settimeout(5)
        try:
            client, _ = self.listener.accept()
        except OSError:
            return
        vehicle = socket.create_connection(self.upstream)
        codec = new_codec(255)
        sel = selectors.DefaultSelector()
        sel.register(client, selectors.EVENT_READ, "client")
        sel.register(vehicle, selectors.EVENT_READ, "vehicle")
        while not self._stop.is_set():
            for key, _ in sel.select(0.05):
                data = key.fileobj.recv(65536)
                if not data:
                    self._stop.set()
                    break
                if self.silent:
                    continue
                if key.data == "client":
                    vehicle.sendall(data)
                    continue
                out = b"".join(bytes(m.get_msgbuf()) for m in codec.parse_buffer(data) or ()
                               if m.get_type() != "BAD_DATA" and m.get_msgId() not in self.drop_ids)
                if out:
                    client.sendall(out)
        client.close()
        vehicle.close()

    def close(self) -> None:
        self._stop.set()
        self.listener.close()
        self.thread.join(2)

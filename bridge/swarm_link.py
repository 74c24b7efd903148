"""Every vehicle's link in one selector loop: read, dispatch to the vehicle or the enemy track, wait on
conditions, send commands and collect their COMMAND_ACKs. Single-threaded: nothing here sleeps except in
`select`, so waits are on messages, never on fixed delays."""

from __future__ import annotations

import selectors
import time
from typing import Callable

from bridge.enemy import EnemyTrack
from bridge.link import Link
from bridge.vehicle import VehicleState
from bridge.wire import AUTOPILOT_COMPID, mavlink as M

ENEMY_TYPES = frozenset({"ADSB_VEHICLE", "OBSTACLE_DISTANCE_3D", "FOLLOW_TARGET"})
EventSink = Callable[[VehicleState, str, str], None]       # (vehicle, kind, detail)


class SwarmLink:
    def __init__(self, links: list[Link], vehicles: list[VehicleState], enemy: EnemyTrack,
                 on_event: EventSink | None = None, clock: Callable[[], float] = time.monotonic):
        self.links, self.vehicles, self.enemy = links, vehicles, enemy
        self.on_event = on_event or (lambda v, kind, detail: None)
        self.clock = clock
        self.selector = self._open_selector()
        self.last_rx_wall_s = -1.0         # when the latest batch of messages was read
        self.rx_messages = 0

    def _open_selector(self):
        selector = selectors.DefaultSelector()
        for i, link in enumerate(self.links):
            selector.register(link.fileno(), selectors.EVENT_READ, i)
        return selector

    def _ready(self, timeout_s: float) -> list[int]:
        """Wait up to timeout_s; the slots of the links with input (a replay overrides this and the clock)."""
        return [key.data for key, _ in self.selector.select(max(0.0, timeout_s))]

    def _done_with(self, i: int) -> None:
        """Link i closed: stop selecting on it."""
        for key in list(self.selector.get_map().values()):
            if key.data == i:
                self.selector.unregister(key.fd)

    def pump(self, timeout_s: float) -> int:
        """Wait up to timeout_s for input, then read and dispatch everything there; returns messages handled."""
        handled = 0
        for i in self._ready(timeout_s):
            link, vehicle = self.links[i], self.vehicles[i]
            messages = link.read()
            now = self.clock()
            if messages:
                self.last_rx_wall_s = now
            for msg in messages:
                handled += 1
                if msg.get_type() in ENEMY_TYPES:
                    if vehicle.sysid is not None and msg.get_srcSystem() == vehicle.sysid:
                        self.enemy.update(msg, now)
                    continue
                for kind, detail in vehicle.handle(msg, now):
                    self.on_event(vehicle, kind, detail)
            if link.closed:
                self._done_with(i)
        for link in self.links:
            link.flush()
        self.rx_messages += handled
        return handled

    def wait(self, cond: Callable[[], bool], timeout_s: float, step_s: float = 0.05) -> bool:
        """Pump until cond() holds (True) or timeout_s passes (False)."""
        deadline = self.clock() + timeout_s
        while not cond():
            left = deadline - self.clock()
            if left <= 0:
                return False
            self.pump(min(left, step_s))
        return True

    def send(self, vehicle: VehicleState, msg) -> None:
        self.links[vehicle.slot].send(msg)

    def take_reply(self, vehicle: VehicleState, match: Callable) -> object | None:
        for msg in vehicle.replies:
            if match(msg):
                vehicle.replies.remove(msg)
                return msg
        return None

    def request(self, vehicle: VehicleState, msg, match: Callable, timeout_s: float = 1.0, tries: int = 3):
        """Send msg and wait for a reply meeting `match`; resend up to `tries` times; None if none came."""
        box: list = []

        def arrived() -> bool:
            if not box:
                reply = self.take_reply(vehicle, match)
                if reply is not None:
                    box.append(reply)
            return bool(box)

        for _ in range(tries):
            self.send(vehicle, msg)
            if self.wait(arrived, timeout_s):
                return box[0]
            if self.links[vehicle.slot].closed:
                return None
        return None

    def command(self, vehicle: VehicleState, command: int, params=(), timeout_s: float = 1.0,
                tries: int = 3) -> int | None:
        """COMMAND_LONG to the vehicle's autopilot; its COMMAND_ACK result, or None without an answer."""
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        msg = M.MAVLink_command_long_message(vehicle.sysid, AUTOPILOT_COMPID, command, 0, *p)
        ack = self.request(vehicle, msg, lambda m: m.get_type() == "COMMAND_ACK" and m.command == command,
                           timeout_s, tries)
        return None if ack is None else int(ack.result)

    def command_all(self, calls: list[tuple[VehicleState, int, tuple]], timeout_s: float = 1.5) -> list[int | None]:
        """Send several commands at once (any vehicles) and collect each one's ACK (in send order per vehicle and
        command id); a command without an ACK is resent once on its own. Returns the results in call order."""
        for vehicle, command, params in calls:
            p = [float(x) for x in params] + [0.0] * (7 - len(params))
            self.send(vehicle, M.MAVLink_command_long_message(vehicle.sysid, AUTOPILOT_COMPID, command, 0, *p))
        results: list[int | None] = [None] * len(calls)

        def collect() -> bool:
            for k, (vehicle, command, _) in enumerate(calls):
                if results[k] is None:
                    ack = self.take_reply(vehicle, lambda m, c=command: m.get_type() == "COMMAND_ACK" and m.command == c)
                    if ack is not None:
                        results[k] = int(ack.result)
            return all(r is not None for r in results)

        if not self.wait(collect, timeout_s):
            for k, (vehicle, command, params) in enumerate(calls):
                if results[k] is None and vehicle.active:
                    results[k] = self.command(vehicle, command, params, timeout_s=0.5, tries=1)
        return results

    def close(self) -> None:
        for link in self.links:
            link.close()
        self.selector.close()

"""Taking control and letting go: the arming and mode sequences of each autopilot, and the hold.

- ArduPilot Copter: DO_SET_MODE GUIDED (custom mode 4), arm (only with --arm), NAV_TAKEOFF to the flight
  altitude; setpoints only once the vehicle is in the air.
- PX4: stream setpoints (the current velocity and yaw) for more than 1 s at more than 2 Hz on the vehicle's own
  clock, arm (only with --arm), then DO_SET_MODE OFFBOARD (main mode 6), retried while PX4 refuses it, each retry
  after streaming for more than 1 s again.
- Hold: DO_SET_MODE LOITER (ArduPilot) or AUTO.LOITER (PX4), to every vehicle still reachable.
Only the vehicles named by the user (one per link) are ever commanded, each by its own system id.
"""

from __future__ import annotations

import time
from typing import Callable

from bridge import setpoints
from bridge.autopilot import Autopilot
from bridge.errors import ArmingError
from bridge.swarm_link import SwarmLink
from bridge.vehicle import VehicleState
from bridge.wire import mavlink as M

PX4_PRESTREAM_S = 1.3        # > 1 s of setpoints before OFFBOARD (vehicle time)
PRESTREAM_WALL_PERIOD_S = 0.05   # and at least 20 Hz of wall time while streaming them
OFFBOARD_TRIES = 4


def result_name(result: int | None) -> str:
    if result is None:
        return "no COMMAND_ACK"
    entry = M.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else str(result)


def _require(results, vehicles, what: str) -> None:
    bad = [f"{v.name}: {result_name(r)}" for v, r in zip(vehicles, results) if r != M.MAV_RESULT_ACCEPTED]
    if bad:
        raise ArmingError(f"{what} refused: " + "; ".join(bad))


def take_control(link: SwarmLink, arm: bool, alt_m: float, say: Callable[[str], None]) -> None:
    vehicles = link.vehicles
    disarmed = [v for v in vehicles if not v.armed]
    if disarmed and not arm:
        names = ", ".join(v.name for v in disarmed)
        raise ArmingError(f"{names} {'is' if len(disarmed) == 1 else 'are'} disarmed; the bridge arms vehicles only "
                          f"when told to (--arm), and only those named with --connect / --sitl")
    ardupilot = [v for v in vehicles if v.autopilot is Autopilot.ARDUPILOT]
    px4 = [v for v in vehicles if v.autopilot is Autopilot.PX4]
    if ardupilot:
        _require(link.command_all([(v, M.MAV_CMD_DO_SET_MODE, v.autopilot.guided_params()) for v in ardupilot]),
                 ardupilot, "GUIDED")
        to_arm = [v for v in ardupilot if not v.armed]
        if to_arm:
            _require(link.command_all([(v, M.MAV_CMD_COMPONENT_ARM_DISARM, (1,)) for v in to_arm]), to_arm, "arming")
            say(f"armed {', '.join(v.name for v in to_arm)}")
        results = link.command_all([(v, M.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, alt_m)) for v in ardupilot])
        for v, r in zip(ardupilot, results):
            if r != M.MAV_RESULT_ACCEPTED:
                say(f"{v.name}: takeoff {result_name(r)} (it may already be flying)")
        for v in ardupilot:
            v.controlled = True
    if px4:
        _px4_offboard(link, px4, say)


def _prestream(link: SwarmLink, vehicles: list[VehicleState], duration_s: float, timeout_s: float = 15.0) -> None:
    """Hold setpoints to each vehicle until each has streamed for duration_s of its own time (time_boot_ms): one per
    new telemetry sample, so the rate holds whatever the vehicle's clock speed, and one every
    PRESTREAM_WALL_PERIOD_S of wall time between samples, since telemetry at the control rate (2 Hz at dt 0.5 s) is
    no faster than PX4's "more than 2 Hz" and any jitter would break the stream."""
    start: dict[int, int] = {}
    last: dict[int, int] = {}
    sent_wall: dict[int, float] = {}

    def stream() -> bool:
        now = time.monotonic()
        for v in vehicles:
            t = v.sample_time_ms()
            if t is None or (last.get(v.slot) == t and now - sent_wall[v.slot] < PRESTREAM_WALL_PERIOD_S):
                continue
            last[v.slot], sent_wall[v.slot] = t, now
            start.setdefault(v.slot, t)
            link.send(v, setpoints.message(setpoints.hold_target(v.sample()), v.sysid, t))
        return all(v.slot in start and last[v.slot] - start[v.slot] > duration_s * 1000 for v in vehicles)

    if not link.wait(stream, timeout_s, step_s=0.01):
        raise ArmingError("PX4 needs setpoints streaming before OFFBOARD, but no telemetry came from "
                          + ", ".join(v.name for v in vehicles if v.slot not in start))


def _px4_offboard(link: SwarmLink, vehicles: list[VehicleState], say: Callable[[str], None]) -> None:
    _prestream(link, vehicles, PX4_PRESTREAM_S)
    to_arm = [v for v in vehicles if not v.armed]
    if to_arm:
        _require(link.command_all([(v, M.MAV_CMD_COMPONENT_ARM_DISARM, (1,)) for v in to_arm]), to_arm, "arming")
        say(f"armed {', '.join(v.name for v in to_arm)}")
    pending = list(vehicles)
    for attempt in range(OFFBOARD_TRIES):
        # A refusal may mean the stream broke (arming or a busy machine left a gap of more than 0.5 s): PX4 then
        # wants more than 1 s of it again, so a retry streams the whole PX4_PRESTREAM_S, not a top-up.
        _prestream(link, pending, 0.2 if attempt == 0 else PX4_PRESTREAM_S)
        results = link.command_all([(v, M.MAV_CMD_DO_SET_MODE, v.autopilot.guided_params()) for v in pending])
        refused = [(v, r) for v, r in zip(pending, results) if r != M.MAV_RESULT_ACCEPTED]
        for v, r in zip(pending, results):
            v.controlled = r == M.MAV_RESULT_ACCEPTED
        pending = [v for v, _ in refused]
        if not pending:
            return
    _require([r for _, r in refused], [v for v, _ in refused], "OFFBOARD")


def wait_airborne(link: SwarmLink, landed_state: bool, timeout_s: float) -> None:
    """Every vehicle in the air (EXTENDED_SYS_STATE, where streamed) with a complete telemetry sample."""
    def up(v: VehicleState) -> bool:
        return v.sample_time_ms() is not None and (v.in_air or not landed_state)

    if not link.wait(lambda: all(up(v) for v in link.vehicles), timeout_s, step_s=0.01):
        late = ", ".join(v.name for v in link.vehicles if not up(v))
        raise ArmingError(f"{late} not in the air with telemetry {timeout_s:g} s after takeoff")


def hold_all(link: SwarmLink, vehicles: list[VehicleState]) -> list[str]:
    """Send the hold to every reachable vehicle; returns the names that did not confirm it."""
    reachable = [v for v in vehicles if v.autopilot is not None and v.sysid is not None
                 and not link.links[v.slot].closed]
    if not reachable:
        return []
    results = link.command_all([(v, M.MAV_CMD_DO_SET_MODE, v.autopilot.hold_params()) for v in reachable], 1.0)
    return [f"{v.name} ({result_name(r)})" for v, r in zip(reachable, results) if r != M.MAV_RESULT_ACCEPTED]

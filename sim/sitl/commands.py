"""COMMAND_LONG / COMMAND_INT: every command gets a COMMAND_ACK (ACCEPTED, DENIED or UNSUPPORTED).

Handled: COMPONENT_ARM_DISARM, DO_SET_MODE, NAV_TAKEOFF (accepted in GUIDED when armed: it flies at once, at the
flight altitude, since the world is 2D), NAV_LOITER_UNLIM (hold), NAV_RETURN_TO_LAUNCH, SET_MESSAGE_INTERVAL,
GET_MESSAGE_INTERVAL, REQUEST_MESSAGE, REQUEST_AUTOPILOT_CAPABILITIES, GET_HOME_POSITION. Anything else is
UNSUPPORTED. A refused command changes nothing.
"""

from __future__ import annotations

import math

from sim.sitl import telemetry
from sim.sitl.modes import FlightMode, mode_from_do_set_mode
from sim.sitl.wire import mavlink

M = mavlink
FORCE_ARM_MAGIC = 21196    # param2 of ARM_DISARM that forces (ArduPilot, PX4)
REQUESTABLE = frozenset(telemetry.BUILDERS)


def handle(v, msg, link, now_us: int) -> None:
    """Run one command for vehicle `v` and ACK it on `link`."""
    command = int(msg.command)
    params = [msg.param1, msg.param2, msg.param3, msg.param4]
    if msg.get_type() == "COMMAND_LONG":
        params += [msg.param5, msg.param6, msg.param7]
    else:
        params += [float(msg.x), float(msg.y), msg.z]
    handler = _COMMANDS.get(command)
    if handler is None:
        result = M.MAV_RESULT_UNSUPPORTED
    elif any(not math.isfinite(p) for p in params[:_USED_PARAMS.get(command, 0)]):
        result = M.MAV_RESULT_DENIED
    else:
        result = handler(v, params, link, now_us)
    if result != M.MAV_RESULT_ACCEPTED:
        v.counters["refused_command"] += 1
    v.counters[f"command_{command}"] += 1
    link.send(M.MAVLink_command_ack_message(command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))


def _arm_disarm(v, p, link, now_us: int) -> int:
    arm, force = p[0] == 1.0, p[1] == FORCE_ARM_MAGIC
    if p[0] not in (0.0, 1.0):
        return M.MAV_RESULT_DENIED
    if arm:
        if v.lost or v.mode is FlightMode.RTL:
            return M.MAV_RESULT_DENIED
        if not v.armed:
            v.armed = True
            v.statustext(M.MAV_SEVERITY_INFO, "armed")
        return M.MAV_RESULT_ACCEPTED
    if v.in_air and not force:
        v.statustext(M.MAV_SEVERITY_WARNING, "disarm denied: flying (force with 21196)")
        return M.MAV_RESULT_DENIED
    if v.armed:
        v.armed = False
        if v.in_air:
            v.crash_requested = True
        v.statustext(M.MAV_SEVERITY_INFO, "disarmed")
    return M.MAV_RESULT_ACCEPTED


def _do_set_mode(v, p, link, now_us: int) -> int:
    mode = mode_from_do_set_mode(v.flavor, p[0], p[1], p[2])
    if mode is None:
        return M.MAV_RESULT_UNSUPPORTED
    return M.MAV_RESULT_ACCEPTED if v.set_mode(mode, now_us) is None else M.MAV_RESULT_DENIED


def _takeoff(v, p, link, now_us: int) -> int:
    # Armed in GUIDED: airborne at once, at the flight altitude (the world is 2D), whatever the other vehicles do.
    if not (v.armed and v.mode is FlightMode.GUIDED):
        return M.MAV_RESULT_DENIED
    v.lift_off()
    return M.MAV_RESULT_ACCEPTED


def _loiter(v, p, link, now_us: int) -> int:
    return M.MAV_RESULT_ACCEPTED if v.set_mode(FlightMode.LOITER, now_us) is None else M.MAV_RESULT_DENIED


def _rtl(v, p, link, now_us: int) -> int:
    return M.MAV_RESULT_ACCEPTED if v.set_mode(FlightMode.RTL, now_us) is None else M.MAV_RESULT_DENIED


def _set_message_interval(v, p, link, now_us: int) -> int:
    # Judge the values as sent: -1.5 is out of range (below -1), not -1 after truncation; ids are whole numbers.
    if p[0] != int(p[0]) or p[1] != int(p[1]) or p[1] < -1:
        return M.MAV_RESULT_DENIED
    msg_id, interval_us = int(p[0]), int(p[1])
    if msg_id not in telemetry.STREAMABLE:
        return M.MAV_RESULT_DENIED
    link.streams.set_interval(msg_id, interval_us)
    return M.MAV_RESULT_ACCEPTED


def _get_message_interval(v, p, link, now_us: int) -> int:
    msg_id = int(p[0])
    if msg_id not in telemetry.STREAMABLE:
        return M.MAV_RESULT_DENIED
    interval = link.streams.interval_us(msg_id)
    link.send(M.MAVLink_message_interval_message(msg_id, interval if interval > 0 else -1))
    return M.MAV_RESULT_ACCEPTED


def _request_message(v, p, link, now_us: int) -> int:
    msg_id = int(p[0])
    if msg_id not in REQUESTABLE:
        return M.MAV_RESULT_DENIED
    link.send(v.build(msg_id, now_us))
    return M.MAV_RESULT_ACCEPTED


def _capabilities(v, p, link, now_us: int) -> int:
    link.send(v.build(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, now_us))
    return M.MAV_RESULT_ACCEPTED


def _home(v, p, link, now_us: int) -> int:
    link.send(v.build(M.MAVLINK_MSG_ID_HOME_POSITION, now_us))
    return M.MAV_RESULT_ACCEPTED


_COMMANDS = {
    M.MAV_CMD_COMPONENT_ARM_DISARM: _arm_disarm,
    M.MAV_CMD_DO_SET_MODE: _do_set_mode,
    M.MAV_CMD_NAV_TAKEOFF: _takeoff,
    M.MAV_CMD_NAV_LOITER_UNLIM: _loiter,
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: _rtl,
    M.MAV_CMD_SET_MESSAGE_INTERVAL: _set_message_interval,
    M.MAV_CMD_GET_MESSAGE_INTERVAL: _get_message_interval,
    M.MAV_CMD_REQUEST_MESSAGE: _request_message,
    M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: _capabilities,
    M.MAV_CMD_GET_HOME_POSITION: _home,
}
HANDLED_COMMANDS = frozenset(_COMMANDS)      # the command ids with a handler; any other is UNSUPPORTED
# How many leading params each command reads (those must be finite).
_USED_PARAMS = {
    M.MAV_CMD_COMPONENT_ARM_DISARM: 2, M.MAV_CMD_DO_SET_MODE: 3, M.MAV_CMD_SET_MESSAGE_INTERVAL: 2,
    M.MAV_CMD_GET_MESSAGE_INTERVAL: 1, M.MAV_CMD_REQUEST_MESSAGE: 1,
}

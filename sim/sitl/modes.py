"""Flight modes and how each autopilot flavour writes them on the wire.

The SITL has one set of behaviours (`FlightMode`) and two ways to announce them:
- ArduPilot copter (`Flavor.ARDUPILOT`): custom_mode is the Copter mode number (GUIDED = 4, LOITER = 5, RTL = 6).
- PX4 (`Flavor.PX4`): custom_mode packs main mode in bits 16-23 and sub mode in bits 24-31
  (OFFBOARD = main 6; AUTO.LOITER = main 4 sub 3; AUTO.RTL = main 4 sub 5; STABILIZED = main 7).
The numbers and the PX4 encoding are the MAVLink contract's (`sim.mavlink.modes`), shared with the bridge.
GUIDED (ArduPilot) and OFFBOARD (PX4) are the same behaviour here: fly the last external setpoint.
"""

from __future__ import annotations

import enum

from sim.mavlink.modes import (COPTER_GUIDED, COPTER_LOITER, COPTER_RTL, COPTER_STABILIZE, PX4_MAIN_AUTO,
                               PX4_MAIN_OFFBOARD, PX4_MAIN_POSCTL, PX4_MAIN_STABILIZED, PX4_SUB_AUTO_LOITER,
                               PX4_SUB_AUTO_RTL, px4_custom_mode, px4_main_sub)
from sim.sitl.wire import mavlink


class Flavor(enum.Enum):
    ARDUPILOT = "ardupilot"
    PX4 = "px4"

    @property
    def mav_autopilot(self) -> int:
        return mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA if self is Flavor.ARDUPILOT else mavlink.MAV_AUTOPILOT_PX4


class FlightMode(enum.Enum):
    """What the vehicle does with its controls."""

    STABILIZE = "STABILIZE"  # no pilot input: keep speed and heading (actions zero)
    GUIDED = "GUIDED"        # fly the last SET_POSITION_TARGET_* (OFFBOARD on PX4)
    LOITER = "LOITER"        # hold: circle at minimum speed (a point mass cannot hover)
    RTL = "RTL"              # fly back to the spawn (home) point, then circle there


ARDUPILOT_COPTER_MODES: dict[FlightMode, int] = {
    FlightMode.STABILIZE: COPTER_STABILIZE,
    FlightMode.GUIDED: COPTER_GUIDED,
    FlightMode.LOITER: COPTER_LOITER,
    FlightMode.RTL: COPTER_RTL,
}
# Copter modes we accept as synonyms of our hold (the vehicle circles instead of hovering).
ARDUPILOT_HOLD_SYNONYMS = {mavlink.COPTER_MODE_BRAKE, mavlink.COPTER_MODE_POSHOLD, mavlink.COPTER_MODE_CIRCLE}

PX4_MODES: dict[FlightMode, tuple[int, int]] = {   # (main, sub)
    FlightMode.STABILIZE: (PX4_MAIN_STABILIZED, 0),
    FlightMode.GUIDED: (PX4_MAIN_OFFBOARD, 0),
    FlightMode.LOITER: (PX4_MAIN_AUTO, PX4_SUB_AUTO_LOITER),
    FlightMode.RTL: (PX4_MAIN_AUTO, PX4_SUB_AUTO_RTL),
}


def custom_mode_of(flavor: Flavor, mode: FlightMode) -> int:
    """The HEARTBEAT custom_mode for a mode."""
    if flavor is Flavor.ARDUPILOT:
        return ARDUPILOT_COPTER_MODES[mode]
    return px4_custom_mode(*PX4_MODES[mode])


def base_mode_of(mode: FlightMode, armed: bool) -> int:
    """HEARTBEAT base_mode flags: custom mode always, GUIDED_ENABLED in GUIDED/OFFBOARD, SAFETY_ARMED when armed."""
    flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
    if mode is FlightMode.GUIDED:
        flags |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    if mode in (FlightMode.LOITER, FlightMode.RTL):
        flags |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    if armed:
        flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    return flags


def mode_from_custom(flavor: Flavor, custom_mode: int) -> FlightMode | None:
    """The mode a SET_MODE / DO_SET_MODE custom_mode asks for, or None if this SITL does not fly it."""
    if flavor is Flavor.ARDUPILOT:
        if custom_mode in ARDUPILOT_HOLD_SYNONYMS:
            return FlightMode.LOITER
        for mode, number in ARDUPILOT_COPTER_MODES.items():
            if number == custom_mode:
                return mode
        return None
    main, sub = px4_main_sub(custom_mode)
    if main == PX4_MAIN_POSCTL:
        return FlightMode.LOITER  # position control with sticks centred is a hold
    for mode, (m, s) in PX4_MODES.items():
        if m == main and (s == sub or m != PX4_MAIN_AUTO):
            return mode
    return None


def mode_from_do_set_mode(flavor: Flavor, param1: float, param2: float, param3: float) -> FlightMode | None:
    """MAV_CMD_DO_SET_MODE: param1 base mode (CUSTOM_MODE_ENABLED required), param2 custom mode (ArduPilot)
    or PX4 main mode with param3 its sub mode."""
    if not int(param1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return None
    if flavor is Flavor.ARDUPILOT:
        return mode_from_custom(flavor, int(param2))
    return mode_from_custom(flavor, px4_custom_mode(int(param2), int(param3)))

"""Which autopilot a HEARTBEAT announces, and how each one writes modes, commands and setpoint masks.

- ArduPilot Copter: custom_mode is the Copter mode number (GUIDED 4, LOITER 5); MAV_CMD_DO_SET_MODE param1
  CUSTOM_MODE_ENABLED, param2 the mode number.
- PX4: custom_mode packs main mode in bits 16-23 and sub mode in bits 24-31 (OFFBOARD main 6; AUTO.LOITER main 4
  sub 3); DO_SET_MODE param2 main, param3 sub. OFFBOARD is accepted only after setpoints have streamed for more
  than 1 s at more than 2 Hz.
Both accept SET_POSITION_TARGET_LOCAL_NED with the masks the bridge sends (POSITION_TARGET_TYPEMASK bits set =
ignored; `sim.mavlink.masks`). The mode numbers are the MAVLink contract's (`sim.mavlink.modes`).
"""

from __future__ import annotations

import enum

from bridge.errors import UnknownAutopilot
from bridge.wire import mavlink as M
from sim.mavlink.modes import (COPTER_GUIDED, COPTER_LOITER, COPTER_MODE_NAMES, PX4_AUTO_SUB_NAMES, PX4_MAIN_AUTO,
                               PX4_MAIN_NAMES, PX4_MAIN_OFFBOARD, PX4_SUB_AUTO_LOITER, px4_main_sub)


class Autopilot(enum.Enum):
    ARDUPILOT = "ArduPilot"
    PX4 = "PX4"

    @property
    def guided_name(self) -> str:
        return "GUIDED" if self is Autopilot.ARDUPILOT else "OFFBOARD"

    def guided_params(self) -> tuple[float, float, float]:
        """DO_SET_MODE (param1, param2, param3) for the external-setpoint mode."""
        if self is Autopilot.ARDUPILOT:
            return float(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(COPTER_GUIDED), 0.0
        return float(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(PX4_MAIN_OFFBOARD), 0.0

    def hold_params(self) -> tuple[float, float, float]:
        """DO_SET_MODE parameters of the hold: Copter LOITER, PX4 AUTO.LOITER."""
        if self is Autopilot.ARDUPILOT:
            return float(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(COPTER_LOITER), 0.0
        return float(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(PX4_MAIN_AUTO), float(PX4_SUB_AUTO_LOITER)

    def in_guided(self, custom_mode: int) -> bool:
        if self is Autopilot.ARDUPILOT:
            return custom_mode == COPTER_GUIDED
        return px4_main_sub(custom_mode)[0] == PX4_MAIN_OFFBOARD

    def mode_name(self, custom_mode: int) -> str:
        if self is Autopilot.ARDUPILOT:
            return COPTER_MODE_NAMES.get(custom_mode, f"mode {custom_mode}")
        main, sub = px4_main_sub(custom_mode)
        name = PX4_MAIN_NAMES.get(main, f"main {main}")
        return f"{name}.{PX4_AUTO_SUB_NAMES.get(sub, sub)}" if main == PX4_MAIN_AUTO and sub else name


def identify(heartbeat, where: str) -> Autopilot:
    """The autopilot a HEARTBEAT announces; UnknownAutopilot for anything else."""
    if heartbeat.autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return Autopilot.ARDUPILOT
    if heartbeat.autopilot == M.MAV_AUTOPILOT_PX4:
        return Autopilot.PX4
    enum_entry = M.enums["MAV_AUTOPILOT"].get(heartbeat.autopilot)
    name = enum_entry.name if enum_entry is not None else str(heartbeat.autopilot)
    raise UnknownAutopilot(f"{where}: autopilot {name} is neither ArduPilot nor PX4; the bridge knows the modes "
                           f"and setpoint masks of those two only")

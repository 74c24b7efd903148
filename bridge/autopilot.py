"""Which autopilot a HEARTBEAT announces, and how each one writes modes, commands and setpoint masks.

- ArduPilot Copter: custom_mode is the Copter mode number (GUIDED 4, LOITER 5); MAV_CMD_DO_SET_MODE param1
  CUSTOM_MODE_ENABLED, param2 the mode number.
- PX4: custom_mode packs main mode in bits 16-23 and sub mode in bits 24-31 (OFFBOARD main 6; AUTO.LOITER main 4
  sub 3); DO_SET_MODE param2 main, param3 sub. OFFBOARD is accepted only after setpoints have streamed for more
  than 1 s at more than 2 Hz.
Both accept SET_POSITION_TARGET_LOCAL_NED with the masks below (POSITION_TARGET_TYPEMASK bits set = ignored).
"""

from __future__ import annotations

import enum

from bridge.errors import UnknownAutopilot
from bridge.wire import mavlink as M

IGNORE_POS = M.POSITION_TARGET_TYPEMASK_X_IGNORE | M.POSITION_TARGET_TYPEMASK_Y_IGNORE | M.POSITION_TARGET_TYPEMASK_Z_IGNORE
IGNORE_VEL = M.POSITION_TARGET_TYPEMASK_VX_IGNORE | M.POSITION_TARGET_TYPEMASK_VY_IGNORE | M.POSITION_TARGET_TYPEMASK_VZ_IGNORE
IGNORE_ACC = M.POSITION_TARGET_TYPEMASK_AX_IGNORE | M.POSITION_TARGET_TYPEMASK_AY_IGNORE | M.POSITION_TARGET_TYPEMASK_AZ_IGNORE
MASK_VELOCITY_YAW = IGNORE_POS | IGNORE_ACC | M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE      # 0x09C7
MASK_ACCEL_YAW_RATE = IGNORE_POS | IGNORE_VEL | M.POSITION_TARGET_TYPEMASK_YAW_IGNORE          # 0x043F

COPTER_GUIDED, COPTER_LOITER = 4, 5
PX4_MAIN_AUTO, PX4_MAIN_OFFBOARD, PX4_SUB_AUTO_LOITER = 4, 6, 3
COPTER_MODE_NAMES = {0: "STABILIZE", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL", 9: "LAND",
                     16: "POSHOLD", 17: "BRAKE"}
PX4_MAIN_NAMES = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED"}
PX4_AUTO_SUB_NAMES = {2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND"}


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
        return (custom_mode >> 16) & 0xFF == PX4_MAIN_OFFBOARD

    def mode_name(self, custom_mode: int) -> str:
        if self is Autopilot.ARDUPILOT:
            return COPTER_MODE_NAMES.get(custom_mode, f"mode {custom_mode}")
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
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

"""How ArduPilot Copter and PX4 write a flight mode in HEARTBEAT / SET_MODE / MAV_CMD_DO_SET_MODE.

- ArduPilot Copter: custom_mode is the Copter mode number (GUIDED 4, LOITER 5, RTL 6); DO_SET_MODE param1
  CUSTOM_MODE_ENABLED, param2 the mode number.
- PX4: custom_mode packs main mode in bits 16-23 and sub mode in bits 24-31 (OFFBOARD main 6; AUTO.LOITER main 4
  sub 3; AUTO.RTL main 4 sub 5; STABILIZED main 7); DO_SET_MODE param2 main, param3 sub.
The SITL announces and accepts these numbers (`sim.sitl.modes`), the bridge asks for and reads them
(`bridge.autopilot`).
"""

from __future__ import annotations

from sim.mavlink.wire import mavlink

COPTER_STABILIZE = mavlink.COPTER_MODE_STABILIZE    # 0
COPTER_GUIDED = mavlink.COPTER_MODE_GUIDED          # 4
COPTER_LOITER = mavlink.COPTER_MODE_LOITER          # 5
COPTER_RTL = mavlink.COPTER_MODE_RTL                # 6
COPTER_MODE_NAMES = {0: "STABILIZE", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL", 9: "LAND",
                     16: "POSHOLD", 17: "BRAKE"}

PX4_MAIN_POSCTL, PX4_MAIN_AUTO, PX4_MAIN_OFFBOARD, PX4_MAIN_STABILIZED = 3, 4, 6, 7
PX4_SUB_AUTO_LOITER, PX4_SUB_AUTO_RTL = 3, 5
PX4_MAIN_NAMES = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED"}
PX4_AUTO_SUB_NAMES = {2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND"}


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """PX4's custom_mode of a (main, sub) mode."""
    return (main << 16) | (sub << 24)


def px4_main_sub(custom_mode: int) -> tuple[int, int]:
    """(main, sub) of a PX4 custom_mode."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF

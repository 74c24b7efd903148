"""SET_POSITION_TARGET_* in, world actions out: how an external setpoint becomes (a_v, heading rate).

Accepted type masks are the ones ArduPilot Copter accepts in GUIDED without a position target
(POSITION_TARGET_TYPEMASK bits, `sim.mavlink.masks`; position and z are always ignored, the world is 2D):

| name                  | mask (hex) | fields used                         |
|-----------------------|------------|-------------------------------------|
| velocity + yaw        | 0x09C7     | vx, vy, yaw                         |
| velocity + yaw rate   | 0x05C7     | vx, vy, yaw_rate                    |
| velocity only         | 0x0DC7     | vx, vy (heading follows velocity)   |
| acceleration + yaw rate | 0x043F   | afx, afy, yaw_rate                  |
| acceleration + yaw    | 0x083F     | afx, afy, yaw                       |
| acceleration only     | 0x0C3F     | afx, afy (heading kept)             |

Only the x/y bits decide which vector is used; z components are ignored whatever their bits say.

Frames: LOCAL_NED / LOCAL_OFFSET_NED (and the GLOBAL_INT frames of SET_POSITION_TARGET_GLOBAL_INT) give NED
vectors; BODY_NED / BODY_OFFSET_NED give (forward, right) vectors rotated by the vehicle's yaw. Yaw is absolute
except in BODY_OFFSET_NED, where it is relative to the current yaw (ArduPilot's rule).

The point-mass world (eq. 2) moves each UAV along its heading with a speed. A setpoint is therefore turned into
the same action a policy produces in training, and applied by `sim.step.step` with the training limits:
- velocity: a_v = (|v_cmd| - v) / dt; heading rate = wrap(heading_cmd - heading) / dt, heading_cmd from the yaw
  target (or the velocity's direction when yaw is ignored), or the commanded yaw rate (NED -> ENU: sign flips).
- acceleration: a_v = the acceleration's component along the heading; heading rate from yaw rate or yaw target.
Both are then clipped by `step` to |a_v| <= accel_max and |rate| <= heading_rate_max, and the speed to its range.
A client that integrates its policy's (a_v, rate) over one step and sends velocity + yaw thus reproduces the
policy's action exactly (to float32 rounding on the wire).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from sim import frames
from sim.mavlink.masks import IGNORE_ACC_XY, IGNORE_POS_XY, IGNORE_VEL_XY, IGNORE_YAW, IGNORE_YAW_RATE
from sim.mavlink.masks import (MASK_ACCEL, MASK_ACCEL_YAW, MASK_ACCEL_YAW_RATE,  # noqa: F401 - the table's masks
                               MASK_VELOCITY, MASK_VELOCITY_YAW, MASK_VELOCITY_YAW_RATE)
from sim.sitl.wire import mavlink

# Sanity bounds (project choice): a setpoint beyond them is refused and counted, not clipped; values within
# them but beyond the world's limits are clipped by `step`, as in training.
MAX_SETPOINT_SPEED_M_S = 100.0
MAX_SETPOINT_ACCEL_M_S2 = 100.0
MAX_SETPOINT_YAW_RATE_RAD_S = 20.0
MAX_SETPOINT_YAW_RAD = 4 * math.pi

LOCAL_FRAMES = {mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_OFFSET_NED}
BODY_FRAMES = {mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED}
GLOBAL_FRAMES = {mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                 mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, mavlink.MAV_FRAME_GLOBAL,
                 mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT}


class Control(enum.Enum):
    VELOCITY = "velocity"
    ACCEL = "acceleration"


class Heading(enum.Enum):
    YAW = "yaw"              # absolute yaw target
    YAW_RATE = "yaw_rate"
    FOLLOW = "follow"        # velocity: face the velocity; acceleration: keep heading


@dataclass(frozen=True)
class Setpoint:
    """One decoded setpoint; vectors in NED (north, east) or, when `body`, (forward, right)."""

    control: Control
    heading: Heading
    vector: tuple[float, float]     # m/s (velocity) or m/s^2 (acceleration)
    body: bool
    yaw_ned_rad: float = 0.0        # absolute target (or relative when yaw_relative)
    yaw_relative: bool = False
    yaw_rate_ned_rad_s: float = 0.0


class SetpointError(ValueError):
    """A setpoint this vehicle refuses (unsupported mask or frame, NaN, out of the sanity bounds)."""


def decode(msg) -> Setpoint:
    """SET_POSITION_TARGET_LOCAL_NED or _GLOBAL_INT -> Setpoint; raises SetpointError with the reason."""
    frame, mask = int(msg.coordinate_frame), int(msg.type_mask)
    if frame not in LOCAL_FRAMES | BODY_FRAMES | GLOBAL_FRAMES:
        raise SetpointError(f"frame {frame} not supported")
    if mask & IGNORE_POS_XY != IGNORE_POS_XY:
        raise SetpointError(f"type_mask 0x{mask:04X}: position targets are not supported (2D point mass)")
    use_vel, use_acc = mask & IGNORE_VEL_XY != IGNORE_VEL_XY, mask & IGNORE_ACC_XY != IGNORE_ACC_XY
    if use_vel == use_acc:
        raise SetpointError(f"type_mask 0x{mask:04X}: give velocity or acceleration, exactly one")
    control = Control.VELOCITY if use_vel else Control.ACCEL
    vector = (msg.vx, msg.vy) if use_vel else (msg.afx, msg.afy)
    bound = MAX_SETPOINT_SPEED_M_S if use_vel else MAX_SETPOINT_ACCEL_M_S2
    _check(vector[0], bound, "x"), _check(vector[1], bound, "y")
    if not mask & IGNORE_YAW:
        heading, yaw, rate = Heading.YAW, _check(msg.yaw, MAX_SETPOINT_YAW_RAD, "yaw"), 0.0
    elif not mask & IGNORE_YAW_RATE:
        heading, yaw, rate = Heading.YAW_RATE, 0.0, _check(msg.yaw_rate, MAX_SETPOINT_YAW_RATE_RAD_S, "yaw_rate")
    else:
        heading, yaw, rate = Heading.FOLLOW, 0.0, 0.0
    return Setpoint(control, heading, (float(vector[0]), float(vector[1])), frame in BODY_FRAMES,
                    yaw_ned_rad=yaw, yaw_relative=frame == mavlink.MAV_FRAME_BODY_OFFSET_NED,
                    yaw_rate_ned_rad_s=rate)


def _check(value: float, bound: float, name: str) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise SetpointError(f"{name} = {value} is not finite")
    if abs(value) > bound:
        raise SetpointError(f"{name} = {value} beyond the sanity bound {bound}")
    return value


def to_action(sp: Setpoint, speed_m_s: float, heading_enu_rad: float, dt_s: float,
              wind_enu_m_s=None) -> tuple[float, float]:
    """(a_v m/s^2, heading rate rad/s ENU) for one world step; `sim.step.step` clips them.

    With a wind (`sim.sitl.air`), a velocity setpoint is tracked over the ground, as ArduPilot's and PX4's velocity
    controllers track it: the UAV flies the air velocity v_cmd - wind, heading along it (a point mass has no nose
    apart from its motion, so a yaw target gives way to that)."""
    yaw_now = float(frames.heading_enu_to_yaw_ned(heading_enu_rad))
    if sp.body:  # (forward, right) -> (north, east) by the current yaw
        c, s = math.cos(yaw_now), math.sin(yaw_now)
        vec_ned = (sp.vector[0] * c - sp.vector[1] * s, sp.vector[0] * s + sp.vector[1] * c)
    else:
        vec_ned = sp.vector
    vec_enu = frames.ned_to_enu(vec_ned)
    windy = wind_enu_m_s is not None and sp.control is Control.VELOCITY
    if windy:
        vec_enu = (vec_enu[0] - wind_enu_m_s[0], vec_enu[1] - wind_enu_m_s[1])
    if sp.control is Control.VELOCITY:
        speed_cmd = math.hypot(vec_enu[0], vec_enu[1])
        a_v = (speed_cmd - speed_m_s) / dt_s
        follow = math.atan2(vec_enu[1], vec_enu[0]) if speed_cmd > 1e-9 else heading_enu_rad
    else:
        a_v = vec_enu[0] * math.cos(heading_enu_rad) + vec_enu[1] * math.sin(heading_enu_rad)
        follow = heading_enu_rad
    if sp.heading is Heading.YAW_RATE:
        rate = float(frames.rate_ned_to_enu(sp.yaw_rate_ned_rad_s))
    else:
        if sp.heading is Heading.YAW and not windy:
            yaw_cmd = yaw_now + sp.yaw_ned_rad if sp.yaw_relative else sp.yaw_ned_rad
            heading_cmd = float(frames.yaw_ned_to_heading_enu(yaw_cmd))
        else:
            heading_cmd = follow
        rate = float(frames.wrap_pi(heading_cmd - heading_enu_rad)) / dt_s
    return float(a_v), rate


def hold_action(speed_m_s: float, speed_min_m_s: float, rate_max_rad_s: float, dt_s: float) -> tuple[float, float]:
    """The hold (LOITER, setpoint timeout): slow to the minimum speed and circle counter-clockwise at the
    turn-rate limit (radius v_min / rate_max), since the point mass cannot hover."""
    return (speed_min_m_s - speed_m_s) / dt_s, rate_max_rad_s


def goto_action(pos_enu_m, speed_m_s: float, heading_enu_rad: float, target_enu_m, speed_cmd_m_s: float,
                dt_s: float) -> tuple[float, float]:
    """Fly toward a point at a commanded speed (RTL)."""
    bearing = math.atan2(target_enu_m[1] - pos_enu_m[1], target_enu_m[0] - pos_enu_m[0])
    return (speed_cmd_m_s - speed_m_s) / dt_s, float(frames.wrap_pi(bearing - heading_enu_rad)) / dt_s

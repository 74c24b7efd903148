"""POSITION_TARGET_TYPEMASK masks of SET_POSITION_TARGET_* (a set bit = that field is ignored).

| name                    | mask (hex) | fields used        |
|-------------------------|------------|--------------------|
| velocity + yaw          | 0x09C7     | vx, vy, yaw        |
| velocity + yaw rate     | 0x05C7     | vx, vy, yaw_rate   |
| velocity only           | 0x0DC7     | vx, vy             |
| acceleration + yaw rate | 0x043F     | afx, afy, yaw_rate |
| acceleration + yaw      | 0x083F     | afx, afy, yaw      |
| acceleration only       | 0x0C3F     | afx, afy           |

The bridge sends velocity + yaw (LOCAL_NED) or acceleration + yaw rate (BODY_NED); the SITL accepts all six.
"""

from __future__ import annotations

from sim.mavlink.wire import mavlink as _m

IGNORE_POS_XY = _m.POSITION_TARGET_TYPEMASK_X_IGNORE | _m.POSITION_TARGET_TYPEMASK_Y_IGNORE        # 0b000000011
IGNORE_VEL_XY = _m.POSITION_TARGET_TYPEMASK_VX_IGNORE | _m.POSITION_TARGET_TYPEMASK_VY_IGNORE      # 0b000011000
IGNORE_ACC_XY = _m.POSITION_TARGET_TYPEMASK_AX_IGNORE | _m.POSITION_TARGET_TYPEMASK_AY_IGNORE      # 0b011000000
IGNORE_POS = IGNORE_POS_XY | _m.POSITION_TARGET_TYPEMASK_Z_IGNORE                                  # 0b000000111
IGNORE_VEL = IGNORE_VEL_XY | _m.POSITION_TARGET_TYPEMASK_VZ_IGNORE                                 # 0b000111000
IGNORE_ACC = IGNORE_ACC_XY | _m.POSITION_TARGET_TYPEMASK_AZ_IGNORE                                 # 0b111000000
IGNORE_YAW = _m.POSITION_TARGET_TYPEMASK_YAW_IGNORE
IGNORE_YAW_RATE = _m.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE

MASK_VELOCITY_YAW = IGNORE_POS | IGNORE_ACC | IGNORE_YAW_RATE              # 0x09C7
MASK_VELOCITY_YAW_RATE = IGNORE_POS | IGNORE_ACC | IGNORE_YAW              # 0x05C7
MASK_VELOCITY = IGNORE_POS | IGNORE_ACC | IGNORE_YAW | IGNORE_YAW_RATE     # 0x0DC7
MASK_ACCEL_YAW_RATE = IGNORE_POS | IGNORE_VEL | IGNORE_YAW                 # 0x043F
MASK_ACCEL_YAW = IGNORE_POS | IGNORE_VEL | IGNORE_YAW_RATE                 # 0x083F
MASK_ACCEL = IGNORE_POS | IGNORE_VEL | IGNORE_YAW | IGNORE_YAW_RATE        # 0x0C3F

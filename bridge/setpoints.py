"""A policy's action -> SET_POSITION_TARGET_LOCAL_NED, in one of two modes.

- `velocity` (mask 0x09C7, LOCAL_NED): integrate the action over the control period from the vehicle's reported
  state (speed, course over the ground) with eq. 2 and its limits, `sim.kinematics.integrate` (v' = clip(v + a T, v_min, v_max), heading' = heading + rate T) and send velocity +
  yaw. The most portable form (MAVSDK's offboard velocity does the same); with T = the world step, a point-mass
  vehicle that applies it over one step reproduces the action. Where the vehicle reports a wind estimate, the
  state is its air velocity and the target the integrated air velocity plus the wind (`Sample.flown`), the yaw
  the nose's (into the wind): the autopilot tracks ground velocity, the policy flies the air mass.
- `acceleration` (mask 0x043F, BODY_NED): forward acceleration a and yaw rate (NED, clockwise: -rate).
Actions are clipped to the scenario's limits first with `sim.step.clip_actions`. Targets are small frozen
dataclasses (`VelocityTarget`, `AccelerationTarget`). Frames through `sim.frames` only.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from bridge.vehicle import Sample
from bridge.wire import AUTOPILOT_COMPID, mavlink as M
from sim import frames
from sim.config import ScenarioConfig
from sim.air import ground_velocity
from sim.kinematics import integrate
from sim.step import clip_actions
from sim.world import speed_limits
from sim.mavlink.masks import MASK_ACCEL_YAW_RATE, MASK_VELOCITY_YAW


class SetpointMode(enum.Enum):
    VELOCITY = "velocity"
    ACCELERATION = "acceleration"


@dataclass(frozen=True)
class VelocityTarget:
    """Velocity + yaw (LOCAL_NED, mask 0x09C7)."""

    vn_m_s: float
    ve_m_s: float
    yaw_ned_rad: float


@dataclass(frozen=True)
class AccelerationTarget:
    """Forward acceleration + yaw rate (BODY_NED, mask 0x043F)."""

    afx_body_m_s2: float
    afy_body_m_s2: float
    yaw_rate_ned_rad_s: float


Target = VelocityTarget | AccelerationTarget


def clip_action(action, cfg: ScenarioConfig) -> tuple[float, float]:
    """(accel m/s^2, heading rate rad/s) clipped as `sim.step` clips them (`sim.step.clip_actions`)."""
    accel, rate = clip_actions(action, cfg)
    return float(accel), float(rate)


def velocity_target(action, sample: Sample, cfg: ScenarioConfig, period_s: float) -> VelocityTarget:
    """The action flown for one control period from the sample, with eq. 2 and its limits (`sim.kinematics`)."""
    accel, rate = clip_action(action, cfg)
    v_min, v_max = speed_limits(cfg, 2)                   # [pursuer, enemy]: a vehicle is a pursuer
    speed_now, heading_now = sample.flown()
    _, speed, heading = integrate(np.zeros(2), np.float64(speed_now), np.float64(heading_now),
                                  accel, rate, period_s, v_min[0], v_max[0])
    if sample.windy:   # flown in the air mass: the ground velocity is the air velocity plus the wind
        vel_enu = ground_velocity(speed, heading, np.asarray(sample.wind_enu_m_s, dtype=np.float64))
    else:
        vel_enu = frames.velocity_enu(speed, heading)
    vel_ned = frames.enu_to_ned(vel_enu)
    return VelocityTarget(float(vel_ned[0]), float(vel_ned[1]), float(frames.heading_enu_to_yaw_ned(heading)))


def acceleration_target(action, cfg: ScenarioConfig) -> AccelerationTarget:
    accel, rate = clip_action(action, cfg)
    return AccelerationTarget(accel, 0.0, float(frames.rate_enu_to_ned(rate)))


def hold_target(sample: Sample | None) -> VelocityTarget:
    """Keep the current velocity and yaw (PX4 needs setpoints streaming before OFFBOARD)."""
    if sample is None:
        return VelocityTarget(0.0, 0.0, 0.0)
    return VelocityTarget(sample.vel_ned_m_s[0], sample.vel_ned_m_s[1], sample.yaw_ned_rad)


def message(target: Target, sysid: int, time_ms: int):
    """The SET_POSITION_TARGET_LOCAL_NED of a target."""
    if isinstance(target, AccelerationTarget):
        return M.MAVLink_set_position_target_local_ned_message(
            time_ms & 0xFFFFFFFF, sysid, AUTOPILOT_COMPID, M.MAV_FRAME_BODY_NED, MASK_ACCEL_YAW_RATE, 0, 0, 0,
            0, 0, 0, target.afx_body_m_s2, target.afy_body_m_s2, 0, 0, target.yaw_rate_ned_rad_s)
    return M.MAVLink_set_position_target_local_ned_message(
        time_ms & 0xFFFFFFFF, sysid, AUTOPILOT_COMPID, M.MAV_FRAME_LOCAL_NED, MASK_VELOCITY_YAW, 0, 0, 0,
        target.vn_m_s, target.ve_m_s, 0, 0, 0, 0, target.yaw_ned_rad, 0)


def type_mask(target: Target) -> int:
    return MASK_ACCEL_YAW_RATE if isinstance(target, AccelerationTarget) else MASK_VELOCITY_YAW


def target_for(mode: SetpointMode, action, sample: Sample, cfg: ScenarioConfig, period_s: float) -> Target:
    if mode is SetpointMode.VELOCITY:
        return velocity_target(action, sample, cfg, period_s)
    return acceleration_target(action, cfg)


def check_actions(actions, shape: tuple[int, ...]) -> np.ndarray:
    actions = np.asarray(actions, dtype=np.float64)
    if actions.shape != shape:
        raise ValueError(f"the policy returned actions of shape {actions.shape}, expected {shape} "
                         f"(worlds, agents, [accel m/s^2, heading rate rad/s])")
    return actions

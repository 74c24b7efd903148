"""Point-mass kinematics of the paper's eq. 2, for every UAV at once (ENU frame)."""

from __future__ import annotations

import numpy as np

from sim.frames import wrap_pi
from sim.geometry import wrap_pi_fast


def integrate(pos_m: np.ndarray, speed_m_s: np.ndarray, heading_rad: np.ndarray,
              accel_m_s2: np.ndarray, heading_rate_rad_s: np.ndarray, dt_s: float,
              speed_min_m_s: np.ndarray, speed_max_m_s: np.ndarray):
    """One step of eq. 2: v' = clip(v + a_v dt), alpha' = alpha + a_alpha dt, p' = p + v' (cos, sin)(alpha') dt.

    Shapes: pos [..., 2]; the rest [...] (speed limits broadcast). The caller clips the actions.
    Returns (pos', speed', heading') with heading wrapped to [-pi, pi).
    """
    speed = np.minimum(np.maximum(speed_m_s + accel_m_s2 * dt_s, speed_min_m_s), speed_max_m_s)
    heading = wrap_pi_fast(np.asarray(heading_rad + heading_rate_rad_s * dt_s))
    step_m = speed * dt_s
    shape = step_m.shape + (2,)
    pos = np.empty(shape if shape == pos_m.shape else np.broadcast_shapes(pos_m.shape, shape))
    pos[..., 0] = step_m * np.cos(heading)
    pos[..., 1] = step_m * np.sin(heading)
    pos += pos_m
    return pos, speed, heading


def turn_then_straight(x_m: np.ndarray, y_m: np.ndarray, heading_rad: np.ndarray, speed_m_s: np.ndarray,
                       cand_heading_rad: np.ndarray, cand_speed_m_s: np.ndarray, times_s: np.ndarray,
                       steps_s: np.ndarray, accel_max_m_s2: float, heading_rate_max_rad_s) -> tuple:
    """Predicted points of the manoeuvres "turn toward heading h at the full rate, then fly straight, changing
    speed toward s at the full acceleration" from states [B] (ENU, headings counter-clockwise from +x), for every
    candidate heading [B, H] and speed [S], at `times_s` [T] (`steps_s` [T]: the intervals between them, the first
    from 0; positions advance by the speed at the end of each interval, as eq. 2 does per step).
    Returns x, y [B, H, S, T] in metres, computed in the inputs' dtype (the scripted enemy plans in float32)."""
    turn = wrap_pi(cand_heading_rad - heading_rad[:, None])
    t = times_s
    rate_t = heading_rate_max_rad_s * t
    head = heading_rad[:, None, None] + np.clip(turn[..., None], -rate_t, rate_t)                  # [B, H, T]
    target = cand_speed_m_s[None, :, None]
    v0 = speed_m_s[:, None, None]
    vel = np.where(target > v0, np.minimum(v0 + accel_max_m_s2 * t, target),
                   np.maximum(v0 - accel_max_m_s2 * t, target))                                   # [B, S, T]
    step_m = (vel * steps_s)[:, None]                                                              # [B, 1, S, T]
    x = x_m[:, None, None, None] + np.cumsum(step_m * np.cos(head)[:, :, None], axis=3)
    y = y_m[:, None, None, None] + np.cumsum(step_m * np.sin(head)[:, :, None], axis=3)
    return x, y

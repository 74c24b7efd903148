"""Point-mass kinematics of the paper's eq. 2, for every UAV at once (ENU frame)."""

from __future__ import annotations

import numpy as np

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

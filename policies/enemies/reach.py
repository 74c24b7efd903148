"""How soon the pursuers could be within capture range of a point: a reachability bound for the enemy's planners.

ENU frame, headings counter-clockwise from east, SI units. For alive pursuer j at p_j (heading psi_j, speed v_j)
and a point q at distance d, a Dubins-like estimate, time to turn plus straight distance / max speed:

    T_j(q) = TURN_SHARE * turn_j(q) / w_max + max(d - r_capture, 0) / v_max + (v_max - v_j)^2 / (2 a_max v_max)

turn_j: how far psi_j is off the bearing to q, less the half-angle under which the capture disc is seen from p_j
(both approximated, see `arrival_own_s`). The last term is the time lost accelerating to v_max. T(q) = min_j T_j(q);
dead pursuers never arrive. The pursuer is taken to react at once and fly its best.

Why the whole turn counts (TURN_SHARE 1): a pursuer's turn radius at full speed is under 5 m (2.5 m/s at pi/6
rad/s), half the capture radius, so what it closes while it turns is small. Counting less of the turn makes the
planner more cautious than it need be: against the hunting pursuit at ratio 1.4 (seed 3000, 60 episodes) a share of
0.25 / 0.5 / 1 gave capture 13 / 12 / 5% and breach 60 / 80 / 92%.

`segment_worst` finds, per pursuer, the point of a straight segment flown at constant speed where the margin
T_j - t_enemy is least, in closed form (the straight-line part of T_j is convex along the segment, the enemy's time
linear), so a leg of any length is checked against every pursuer without sampling it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.config import ScenarioConfig
from sim.world import World

TURN_SHARE = 1.0
_FAR_M = 1e6          # where dead pursuers are put


@dataclass(frozen=True)
class Pursuers:
    """The alive pursuers of B worlds as the bound sees them ([B, U] each; dead ones far away)."""

    x_m: np.ndarray
    y_m: np.ndarray
    cos_h: np.ndarray
    sin_h: np.ndarray
    accel_loss_s: np.ndarray
    capture_radius_m: float
    speed_max_m_s: float
    turn_s_per_rad: float

    @classmethod
    def of(cls, world: World, cfg: ScenarioConfig, dtype=np.float32) -> "Pursuers":
        U = world.n_pursuer_slots
        alive = world.alive[:, :U]
        v_max = cfg.pursuer_speed_max_m_s
        v = world.speed_m_s[:, :U]
        h = world.heading_rad[:, :U]
        return cls(x_m=np.where(alive, world.pos_m[:, :U, 0], _FAR_M).astype(dtype),
                   y_m=np.where(alive, world.pos_m[:, :U, 1], _FAR_M).astype(dtype),
                   cos_h=np.cos(h).astype(dtype), sin_h=np.sin(h).astype(dtype),
                   accel_loss_s=((v_max - np.minimum(v, v_max)) ** 2 / (2 * cfg.accel_max_m_s2 * v_max)).astype(dtype),
                   capture_radius_m=float(cfg.capture_radius_m), speed_max_m_s=float(v_max),
                   turn_s_per_rad=TURN_SHARE / cfg.heading_rate_max_rad_s)

    def _shape(self, a: np.ndarray, ndim: int) -> np.ndarray:
        """[B, U] -> [B, 1, ..., 1, U] for points of `ndim` dimensions ([B, ...])."""
        return a.reshape(a.shape[0], *([1] * (ndim - 1)), a.shape[1])

    def arrival_each_s(self, qx: np.ndarray, qy: np.ndarray) -> np.ndarray:
        """[B, ..., U] T_j(q) for points q [B, ...] (ENU metres), every pursuer at every point."""
        return self.arrival_own_s(qx[..., None], qy[..., None])

    def arrival_own_s(self, qx: np.ndarray, qy: np.ndarray) -> np.ndarray:
        """[B, ..., U] T_j(q_j) for points [B, ..., U] whose last axis is the pursuer's own (or 1: shared)."""
        nd = qx.ndim - 1
        # the same operations in the same order as the plain expressions in the comments, written into a few
        # buffers (these are the planners' biggest arrays; fresh temporaries cost more than the arithmetic)
        dx = qx - self._shape(self.x_m, nd)
        dy = qy - self._shape(self.y_m, nd)
        d = dx * dx
        d += dy * dy
        np.sqrt(d, out=d)                                       # d = sqrt(dx^2 + dy^2)
        r = self.capture_radius_m
        inv_d = np.maximum(d, 1e-6)
        np.divide(1.0, inv_d, out=inv_d)                        # 1 / max(d, 1e-6)
        # how far the pursuer's heading is off its bearing to q, less the capture disc's half-angle: the angles
        # from their cosine and sine by (1 - cos) pi / 2 and the sine itself (within 0.33 rad and 0.58 rad; this is
        # the planners' inner loop, where arccos and arcsin cost more than everything else together)
        dx *= self._shape(self.cos_h, nd)
        dy *= self._shape(self.sin_h, nd)
        off = dx
        off += dy
        off *= inv_d                                            # cos_off = (dx cos + dy sin) / d
        np.subtract(1.0, off, out=off)
        off *= np.pi / 2
        inv_d *= r
        np.minimum(inv_d, 1.0, out=inv_d)
        off -= inv_d                                            # (1 - cos_off) pi / 2 - min(r / d, 1)
        t = d - r
        np.maximum(t, 0.0, out=t)
        t /= self.speed_max_m_s                                 # max(d - r, 0) / v_max
        np.maximum(off, 0.0, out=off)
        off *= self.turn_s_per_rad
        off += self._shape(self.accel_loss_s, nd)
        t += off                                                # + turn x max(off, 0) + accel loss
        t[d <= r] = 0.0
        return t

    def arrival_s(self, qx: np.ndarray, qy: np.ndarray) -> np.ndarray:
        """[B, ...] T(q) = min_j T_j(q)."""
        return self.arrival_each_s(qx, qy).min(axis=-1)

    def segment_worst(self, sx, sy, ux, uy, length_m, enemy_speed_m_s: float):
        """Per pursuer, the distance along each segment [B, C] (start s, unit direction u, length) at which
        T_j(q) - t_enemy(q) is least, for an enemy flying it at `enemy_speed_m_s`: [B, C, U] metres from the start.
        """
        wx = self._shape(self.x_m, 2) - sx[..., None]
        wy = self._shape(self.y_m, 2) - sy[..., None]
        along = wx * ux[..., None] + wy * uy[..., None]
        across = np.abs(wx * uy[..., None] - wy * ux[..., None])
        k = self.speed_max_m_s / enemy_speed_m_s
        if k >= 1.0:          # an enemy no faster than the pursuers: the margin only shrinks along the segment
            return np.broadcast_to(length_m[..., None], along.shape)
        s = along + across * (k / np.sqrt(1.0 - k * k))
        return np.clip(s, 0.0, length_m[..., None])

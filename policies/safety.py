"""A safety layer for a learned enemy: it keeps the actor's action unless that action leaves the enemy with no way
to stay clear of the battlefield edge and the NFZs (not in the paper).

Why: the enemy's observation (`sim.observe`) sees NFZs only inside its radar fan and the edge only through its
own (x, y), and the co-trained enemy flew into one or the other in 8-10% of the episodes, early and far from any
pursuer (docs/RESULTS.md, "Learning"). The pursuers fly with safety rules of their own (`policies.scripted`); this
gives the learned enemy the same kind of help, so a figure against it measures the pursuit, not its crashes.

The rule (batched over worlds, no loop):
- Escape manoeuvres: "turn toward heading h at the full heading rate, then fly straight", for 12 headings round
  the current one, at the minimum and at the maximum speed, over 8 s (long enough to turn round at pi/6 rad/s).
  A manoeuvre is clear when every point of it stays `margin_m` beyond the collision distance of every NFZ edge and
  the battlefield edge (nearest 3 NFZs).
- The actor's action is kept when, one step after it, the enemy is clear and at least one escape manoeuvre from
  there is clear (so the layer never forces a turn it could have made a step later).
- Otherwise the enemy flies the first step of the clear escape manoeuvre from its current state whose heading is
  nearest the one the actor asked for (the least-violating one when none is clear).
Frames: ENU, headings from +x counter-clockwise (as `sim.world`).
"""

from __future__ import annotations

import numpy as np

from sim.config import ScenarioConfig
from sim.frames import wrap_pi
from sim.policy import steer
from sim.world import World

ESCAPE_HEADINGS = 12
ESCAPE_TIMES_S = np.array([0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0])
MARGIN_M = 3.0                 # metres beyond the collision distance that an escape manoeuvre keeps
NEAREST_NFZS = 3


def _clearance(cfg: ScenarioConfig, world: World, x: np.ndarray, y: np.ndarray, margin_m: float) -> np.ndarray:
    """Least distance (m) beyond the collision distance + margin from points (x, y) [B, ...] to the battlefield edge
    and the nearest NFZ edges; negative means too close."""
    need = cfg.danger_dist_m + margin_m
    extra = (1,) * (x.ndim - 1)
    edge = np.minimum(np.minimum(x, cfg.width_m - x), np.minimum(y, cfg.height_m - y)) - need
    B = world.batch_size
    if world.nfz_center_m.shape[1] == 0:
        return edge
    ex, ey = world.pos_m[:, -1, 0], world.pos_m[:, -1, 1]
    nfz_r = np.where(world.nfz_present, world.nfz_radius_m, -np.inf)
    nx, ny = world.nfz_center_m[..., 0], world.nfz_center_m[..., 1]
    near = np.argsort(np.hypot(nx - ex[:, None], ny - ey[:, None]) - nfz_r, axis=1)[:, :NEAREST_NFZS]
    nx, ny = np.take_along_axis(nx, near, 1), np.take_along_axis(ny, near, 1)
    nr = np.take_along_axis(nfz_r, near, 1)
    d = np.hypot(x[..., None] - nx.reshape(B, *extra, -1), y[..., None] - ny.reshape(B, *extra, -1))
    nfz = np.where(np.isfinite(nr).reshape(B, *extra, -1), d - nr.reshape(B, *extra, -1) - need, np.inf)
    return np.minimum(edge, nfz.min(axis=-1))


def _escapes(cfg: ScenarioConfig, x, y, heading, speed):
    """Escape manoeuvres from states [B]: candidate headings and speeds [B, C] and their points x, y [B, C, T]."""
    rel = np.linspace(-np.pi, np.pi, ESCAPE_HEADINGS, endpoint=False)
    cand_h = heading[:, None] + rel[None]                                          # [B, H]
    speeds = np.array([cfg.evader_speed_min_m_s, cfg.evader_speed_max_m_s])
    t = ESCAPE_TIMES_S
    dt = np.diff(t, prepend=0.0)
    turn = wrap_pi(cand_h - heading[:, None])
    head = heading[:, None, None] + np.clip(turn[..., None], -cfg.heading_rate_max_rad_s * t,
                                            cfg.heading_rate_max_rad_s * t)        # [B, H, T]
    up = speeds[None, :, None] > speed[:, None, None]
    vel = np.where(up, np.minimum(speed[:, None, None] + cfg.accel_max_m_s2 * t, speeds[None, :, None]),
                   np.maximum(speed[:, None, None] - cfg.accel_max_m_s2 * t, speeds[None, :, None]))  # [B, S, T]
    step = (vel * dt)[:, None]                                                      # [B, 1, S, T]
    px = x[:, None, None, None] + np.cumsum(step * np.cos(head)[:, :, None], axis=3)   # [B, H, S, T]
    py = y[:, None, None, None] + np.cumsum(step * np.sin(head)[:, :, None], axis=3)
    B, H, S = len(x), ESCAPE_HEADINGS, len(speeds)
    return (np.repeat(cand_h, S, axis=1), np.tile(speeds, (B, H)), px.reshape(B, H * S, -1),
            py.reshape(B, H * S, -1))


def shield_evader(world: World, cfg: ScenarioConfig, actions: np.ndarray, margin_m: float = MARGIN_M) -> np.ndarray:
    """`actions` [B, A, 2] (physical units) with the enemy's row (the last) made safe as the module docstring says;
    the pursuers' rows are returned unchanged. Worlds whose enemy is already lost are left alone."""
    actions = np.array(actions, dtype=np.float64, copy=True)
    a = np.clip(actions[:, -1, 0], -cfg.accel_max_m_s2, cfg.accel_max_m_s2)
    w = np.clip(actions[:, -1, 1], -cfg.heading_rate_max_rad_s, cfg.heading_rate_max_rad_s)
    x0, y0 = world.pos_m[:, -1, 0], world.pos_m[:, -1, 1]
    h0, v0 = world.heading_rad[:, -1], world.speed_m_s[:, -1]
    # one step of eq. 2 with the actor's action
    v1 = np.clip(v0 + a * cfg.dt_s, cfg.evader_speed_min_m_s, cfg.evader_speed_max_m_s)
    h1 = h0 + w * cfg.dt_s
    x1, y1 = x0 + v1 * np.cos(h1) * cfg.dt_s, y0 + v1 * np.sin(h1) * cfg.dt_s
    _, _, ex, ey = _escapes(cfg, x1, y1, h1, v1)
    ok_next = _clearance(cfg, world, x1, y1, margin_m) > 0.0
    ok_escape = (_clearance(cfg, world, ex, ey, margin_m) > 0.0).all(axis=2).any(axis=1)
    keep = ok_next & ok_escape | ~world.alive[:, -1]
    if keep.all():
        return actions
    cand_h, cand_v, px, py = _escapes(cfg, x0, y0, h0, v0)
    clear = _clearance(cfg, world, px, py, margin_m)                                 # [B, C, T]
    feasible = (clear > 0.0).all(axis=2)
    violation = np.maximum(-clear, 0.0).sum(axis=2)
    score = np.where(feasible, -np.abs(wrap_pi(cand_h - h1[:, None])), -1e6 - violation)
    best = np.argmax(score, axis=1)
    rows = np.arange(world.batch_size)
    heading_cmd = np.array(world.heading_rad, dtype=np.float64, copy=True)
    speed_cmd = np.array(world.speed_m_s, dtype=np.float64, copy=True)
    heading_cmd[:, -1] = cand_h[rows, best]
    speed_cmd[:, -1] = cand_v[rows, best]
    safe = steer(world, cfg, heading_cmd, speed_cmd)[:, -1]
    actions[~keep, -1] = safe[~keep]
    return actions


def shielded(policy):
    """The policy `fn(world, cfg) -> [B, A, 2]` with its enemy row passed through `shield_evader`."""
    def fly(world: World, cfg: ScenarioConfig) -> np.ndarray:
        return shield_evader(world, cfg, policy(world, cfg))
    fly.__name__ = f"shielded_{getattr(policy, '__name__', type(policy).__name__)}"
    return fly

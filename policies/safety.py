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
from sim.kinematics import integrate, turn_then_straight
from sim.policy import steer
from sim.world import World

ESCAPE_HEADINGS = 12
ESCAPE_TIMES_S = np.array([0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0])
ESCAPE_STEPS_S = np.diff(ESCAPE_TIMES_S, prepend=0.0)
MARGIN_M = 3.0                 # metres beyond the collision distance that an escape manoeuvre keeps
NEAREST_NFZS = 3


def _nearest_nfzs(world: World) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centres x, y and radii [B, K'] of the NFZs nearest the enemy by edge distance (absent ones: radius -inf)."""
    ex, ey = world.pos_m[:, -1, 0], world.pos_m[:, -1, 1]
    nfz_r = np.where(world.nfz_present, world.nfz_radius_m, -np.inf)
    nx, ny = world.nfz_center_m[..., 0], world.nfz_center_m[..., 1]
    near = np.argsort(np.hypot(nx - ex[:, None], ny - ey[:, None]) - nfz_r, axis=1)[:, :NEAREST_NFZS]
    return np.take_along_axis(nx, near, 1), np.take_along_axis(ny, near, 1), np.take_along_axis(nfz_r, near, 1)


def _clearance(cfg: ScenarioConfig, nfzs: tuple, x: np.ndarray, y: np.ndarray, margin_m: float) -> np.ndarray:
    """Least distance (m) beyond the collision distance + margin from points (x, y) [B, ...] to the battlefield edge
    and the NFZs `nfzs` (`_nearest_nfzs`); negative means too close."""
    need = cfg.danger_dist_m + margin_m
    edge = np.minimum(np.minimum(x, cfg.width_m - x), np.minimum(y, cfg.height_m - y)) - need
    nx, ny, nr = nfzs
    if nr.shape[1] == 0:
        return edge
    shape = (x.shape[0],) + (1,) * (x.ndim - 1) + (-1,)
    d = np.hypot(x[..., None] - nx.reshape(shape), y[..., None] - ny.reshape(shape))
    nfz = np.where(np.isfinite(nr).reshape(shape), d - nr.reshape(shape) - need, np.inf)
    return np.minimum(edge, nfz.min(axis=-1))


def _escapes(cfg: ScenarioConfig, x, y, heading, speed):
    """Escape manoeuvres from states [B]: candidate headings and speeds [B, C] and their points x, y [B, C, T]."""
    rel = np.linspace(-np.pi, np.pi, ESCAPE_HEADINGS, endpoint=False)
    cand_h = heading[:, None] + rel[None]                                          # [B, H]
    speeds = np.array([cfg.evader_speed_min_m_s, cfg.evader_speed_max_m_s])
    px, py = turn_then_straight(x, y, heading, speed, cand_h, speeds, ESCAPE_TIMES_S, ESCAPE_STEPS_S,
                                cfg.accel_max_m_s2, cfg.heading_rate_max_rad_s)     # [B, H, S, T]
    B, H, S = len(x), ESCAPE_HEADINGS, len(speeds)
    return (np.repeat(cand_h, S, axis=1), np.tile(speeds, (B, H)), px.reshape(B, H * S, -1),
            py.reshape(B, H * S, -1))


def safe_evader_action(world: World, cfg: ScenarioConfig, action: np.ndarray, margin_m: float = MARGIN_M) -> np.ndarray:
    """The enemy's action [B, 2] (accel m/s^2, heading rate rad/s) made safe as the module docstring says; a new
    array. Worlds whose enemy is already lost keep theirs."""
    action = np.array(action, dtype=np.float64, copy=True)
    a = np.clip(action[:, 0], -cfg.accel_max_m_s2, cfg.accel_max_m_s2)
    w = np.clip(action[:, 1], -cfg.heading_rate_max_rad_s, cfg.heading_rate_max_rad_s)
    pos0, h0, v0 = world.pos_m[:, -1], world.heading_rad[:, -1], world.speed_m_s[:, -1]
    pos1, v1, h1 = integrate(pos0, v0, h0, a, w, cfg.dt_s, cfg.evader_speed_min_m_s, cfg.evader_speed_max_m_s)
    nfzs = _nearest_nfzs(world)
    _, _, ex, ey = _escapes(cfg, pos1[:, 0], pos1[:, 1], h1, v1)
    ok_next = _clearance(cfg, nfzs, pos1[:, 0], pos1[:, 1], margin_m) > 0.0
    ok_escape = (_clearance(cfg, nfzs, ex, ey, margin_m) > 0.0).all(axis=2).any(axis=1)
    keep = ok_next & ok_escape | ~world.alive[:, -1]
    if keep.all():
        return action
    cand_h, cand_v, px, py = _escapes(cfg, pos0[:, 0], pos0[:, 1], h0, v0)
    clear = _clearance(cfg, nfzs, px, py, margin_m)                                  # [B, C, T]
    feasible = (clear > 0.0).all(axis=2)
    violation = np.maximum(-clear, 0.0).sum(axis=2)
    score = np.where(feasible, -np.abs(wrap_pi(cand_h - h1[:, None])), -1e6 - violation)
    best = np.argmax(score, axis=1)
    rows = np.arange(world.batch_size)
    heading_cmd = np.array(world.heading_rad, dtype=np.float64, copy=True)
    speed_cmd = np.array(world.speed_m_s, dtype=np.float64, copy=True)
    heading_cmd[:, -1] = cand_h[rows, best]
    speed_cmd[:, -1] = cand_v[rows, best]
    action[~keep] = steer(world, cfg, heading_cmd, speed_cmd)[~keep, -1]
    return action


def shield_evader(world: World, cfg: ScenarioConfig, actions: np.ndarray, margin_m: float = MARGIN_M) -> np.ndarray:
    """`actions` [B, A, 2] (physical units) with the enemy's row (the last) made safe (`safe_evader_action`); the
    pursuers' rows are returned unchanged."""
    actions = np.array(actions, dtype=np.float64, copy=True)
    actions[:, -1] = safe_evader_action(world, cfg, actions[:, -1], margin_m)
    return actions


def shielded(policy):
    """The policy `fn(world, cfg) -> [B, A, 2]` with its enemy row passed through `shield_evader`."""
    def fly(world: World, cfg: ScenarioConfig) -> np.ndarray:
        return shield_evader(world, cfg, policy(world, cfg))
    fly.__name__ = f"shielded_{getattr(policy, '__name__', type(policy).__name__)}"
    return fly

"""The planning attacker's candidate paths and their figures (`policies.enemies.planning` scores and picks one).

Frame: ENU, headings and bearings counter-clockwise from east; SI units; float32 (these are the planner's big
arrays). Every path is flown at the enemy's maximum speed:
- leg 1: turn toward heading h at the full heading rate, then straight, for tau seconds. A junction is where leg 1
  ends: the enemy itself (no leg 1), the grid (LEG1_HEADINGS headings evenly round the current one x
  LEG1_DURATIONS_S), and last the current plan's (its heading, the time it has left);
- leg 2: straight from the junction to an entry point just inside the PA edge: the VISIBLE entry points (of
  ENTRY_BEARINGS evenly round the PA, fixed in the world) nearest the junction's bearing from the PA, the half of
  the edge it can see; the plan's junction: round the plan's own entry point. The turn onto leg 2 is spent at the
  junction (its angle / the heading rate), then the time to speed up. A leg that would enter the PA before its entry
  point `crosses`: it is a path to a nearer entry point, which another candidate flies.

Figures per path, against the pursuers' reach T(q) (`policies.enemies.reach`) at the enemy's own time t there:
- `advantage`: the least (T(q) - t) / (t + TIME_OFFSET_S) over the path;
- `near_s`: the least T(q) - t over the first NEAR_S seconds;
- `clear_m`: the least clearance beyond danger_dist_m + CLEARANCE_M from the NFZs and the battlefield edge;
- `arrive_s`: when it enters the PA.
Leg 1 is sampled every time step; leg 2 is checked against each pursuer at its worst point in closed form
(`Pursuers.segment_worst`) and at its end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from policies.enemies.reach import Pursuers
from sim.config import ScenarioConfig
from sim.frames import wrap_pi
from sim.world import World

LEG1_HEADINGS = 12
LEG1_DURATIONS_S = (3.0, 6.0, 10.0, 15.0)
ENTRY_BEARINGS = 16
VISIBLE = 9
TIME_OFFSET_S = 4.0
NEAR_S = 5.0
CLEARANCE_M = 4.0
ENTRY_INSET_M = 0.5       # entry points this far inside the PA edge, so that flying to one is a breach
INF = np.float32(1e9)
F = np.float32


def entry_bearings_rad() -> np.ndarray:
    """[ENTRY_BEARINGS] bearings of the entry points from the PA centre (rad, ENU, CCW from east)."""
    return np.arange(ENTRY_BEARINGS) * (2 * np.pi / ENTRY_BEARINGS)


def relative_headings_rad() -> np.ndarray:
    """[LEG1_HEADINGS] the grid's leg-1 headings relative to the current heading."""
    return np.linspace(-np.pi, np.pi, LEG1_HEADINGS, endpoint=False)


def entry_points_m(world: World, bearing_rad: np.ndarray) -> np.ndarray:
    """[B, ..., 2] ENU entry points on bearings [B, ...] from each world's PA centre."""
    shape = (-1,) + (1,) * (np.ndim(bearing_rad) - 1)
    r = (world.pa_radius_m - ENTRY_INSET_M).reshape(shape)
    return np.stack([world.pa_center_m[:, 0].reshape(shape) + r * np.cos(bearing_rad),
                     world.pa_center_m[:, 1].reshape(shape) + r * np.sin(bearing_rad)], axis=-1)


@dataclass(frozen=True)
class Junctions:
    """[B, J] per junction: position, time, heading and speed there, and leg 1's figures up to it (`entered_s`:
    when leg 1 entered the PA, INF if it did not)."""

    x: np.ndarray
    y: np.ndarray
    t_s: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    advantage: np.ndarray
    near_s: np.ndarray
    clear_m: np.ndarray
    entered_s: np.ndarray


@dataclass(frozen=True)
class Paths:
    """[B, J * VISIBLE] per path (junction-major): its entry point's index and its figures."""

    entry: np.ndarray
    advantage: np.ndarray
    near_s: np.ndarray
    clear_m: np.ndarray
    arrive_s: np.ndarray
    crosses: np.ndarray


def leg1_points(world: World, cfg: ScenarioConfig, cand_h: np.ndarray, times: np.ndarray):
    """Points x, y [B, H, T], headings [B, H, T] and speeds [B, 1, T] at `times` [T] of "turn toward cand_h [B, H]
    at the full rate, then straight, speeding up to the maximum" (eq. 2 with the scenario's limits)."""
    ex, ey = world.pos_m[:, -1, 0].astype(F), world.pos_m[:, -1, 1].astype(F)
    h0 = world.heading_rad[:, -1].astype(F)
    v0 = world.speed_m_s[:, -1].astype(F)
    w = F(cfg.heading_rate_max_rad_s)
    turn = wrap_pi(cand_h - h0[:, None]).astype(F)
    head = h0[:, None, None] + np.clip(turn[..., None], -w * times, w * times)           # [B, H, T]
    vel = np.minimum(v0[:, None] + F(cfg.accel_max_m_s2) * times, F(cfg.evader_speed_max_m_s))   # [B, T]
    step_m = (vel * np.diff(times, prepend=F(0.0)))[:, None]                               # [B, 1, T]
    x = ex[:, None, None] + np.cumsum(step_m * np.cos(head), axis=2)
    y = ey[:, None, None] + np.cumsum(step_m * np.sin(head), axis=2)
    return x, y, head, vel[:, None]


def clearance_m(world: World, cfg: ScenarioConfig, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """[B, ...] metres beyond danger_dist_m + CLEARANCE_M from the battlefield edge and every NFZ, points [B, ...]."""
    need = F(cfg.danger_dist_m + CLEARANCE_M)
    edge = _edge(cfg, x, y) - need
    K = world.nfz_radius_m.shape[1]
    if K == 0:
        return edge
    shape = (x.shape[0],) + (1,) * (x.ndim - 1) + (K,)
    nx = world.nfz_center_m[..., 0].astype(F).reshape(shape)
    ny = world.nfz_center_m[..., 1].astype(F).reshape(shape)
    nr = np.where(world.nfz_present, world.nfz_radius_m, -1e6).astype(F).reshape(shape)
    d = np.sqrt((x[..., None] - nx) ** 2 + (y[..., None] - ny) ** 2) - nr - need
    return np.minimum(edge, d.min(axis=-1))


def _edge(cfg: ScenarioConfig, x, y):
    return np.minimum(np.minimum(x, F(cfg.width_m) - x), np.minimum(y, F(cfg.height_m) - y))


def segment_clearance_m(world: World, cfg: ScenarioConfig, sx, sy, ux, uy, length) -> np.ndarray:
    """[B, C] clearance of straight segments [B, C] (start, unit direction, length): from each NFZ at the segment's
    closest point, from the battlefield edge at its ends (the field shrunk by the margin is convex)."""
    need = F(cfg.danger_dist_m + CLEARANCE_M)
    edge = np.minimum(_edge(cfg, sx, sy), _edge(cfg, sx + ux * length, sy + uy * length)) - need
    if world.nfz_radius_m.shape[1] == 0:
        return edge
    nx = world.nfz_center_m[..., 0].astype(F)[:, None]
    ny = world.nfz_center_m[..., 1].astype(F)[:, None]
    nr = np.where(world.nfz_present, world.nfz_radius_m, -1e6).astype(F)[:, None]
    wx, wy = nx - sx[..., None], ny - sy[..., None]
    s = np.clip(wx * ux[..., None] + wy * uy[..., None], 0.0, length[..., None])
    d = np.sqrt((wx - s * ux[..., None]) ** 2 + (wy - s * uy[..., None]) ** 2) - nr - need
    return np.minimum(edge, d.min(axis=-1))


def junctions(world: World, cfg: ScenarioConfig, reach: Pursuers, plan_heading: np.ndarray,
              plan_tau_s: np.ndarray) -> Junctions:
    """The J = 1 + LEG1_HEADINGS x len(LEG1_DURATIONS_S) + 1 junctions (module docstring); the plan's is the
    enemy itself where `plan_tau_s` [B] is under one step."""
    B, dt = world.batch_size, cfg.dt_s
    n_t = int(np.ceil(max(LEG1_DURATIONS_S) / dt - 1e-9))
    times = (dt * np.arange(1, n_t + 1)).astype(F)                                         # [T]
    h0 = world.heading_rad[:, -1].astype(F)
    cand_h = np.concatenate([h0[:, None] + relative_headings_rad()[None], plan_heading[:, None]], axis=1).astype(F)
    lx, ly, lhead, lvel = leg1_points(world, cfg, cand_h, times)                           # [B, H + 1, T]
    cx, cy = world.pa_center_m[:, 0].astype(F), world.pa_center_m[:, 1].astype(F)
    r_in = (world.pa_radius_m - ENTRY_INSET_M).astype(F)
    inside = (lx - cx[:, None, None]) ** 2 + (ly - cy[:, None, None]) ** 2 < (r_in ** 2)[:, None, None]
    entered = np.logical_or.accumulate(inside, axis=2)
    counts = ~np.concatenate([np.zeros(entered.shape[:2] + (1,), bool), entered[..., :-1]], axis=2)  # up to entering
    margin = reach.arrival_s(lx, ly) - times
    # prefix minima: leg 1's figures up to each sample
    adv = np.minimum.accumulate(np.where(counts, margin / (times + F(TIME_OFFSET_S)), INF), axis=2)
    near = np.minimum.accumulate(np.where(counts & (times <= NEAR_S), margin, INF), axis=2)
    clear = np.minimum.accumulate(np.where(counts, clearance_m(world, cfg, lx, ly), INF), axis=2)
    entered_s = np.where(entered.any(axis=2), times[np.argmax(entered, axis=2)], INF)     # [B, H + 1]

    H = LEG1_HEADINGS
    k_grid = np.minimum([int(round(t / dt)) - 1 for t in LEG1_DURATIONS_S], n_t - 1)       # [D]
    k_plan = np.clip(np.round(plan_tau_s / dt).astype(np.int64) - 1, 0, n_t - 1)           # [B]
    plan_leg1 = plan_tau_s >= dt - 1e-9
    rows = np.arange(B)

    def join(here, a):            # [B, J]: the enemy's own value, a [B, H + 1, T] at the grid's and the plan's
        grid = a[:, :H][:, :, k_grid].reshape(B, -1)                                      # heading-major
        return np.concatenate([here[:, None], grid, np.where(plan_leg1, a[rows, H, k_plan], here)[:, None]],
                              axis=1).astype(F)

    ex, ey = world.pos_m[:, -1, 0].astype(F), world.pos_m[:, -1, 1].astype(F)
    none = np.full(B, INF, F)
    t_at = np.broadcast_to(times, lx.shape)
    reached = np.where(entered_s[..., None] <= t_at, entered_s[..., None], INF)            # entered by then
    return Junctions(x=join(ex, lx), y=join(ey, ly), t_s=join(np.zeros(B, F), t_at), heading=join(h0, lhead),
                     speed=join(world.speed_m_s[:, -1].astype(F), np.broadcast_to(lvel, lx.shape)),
                     advantage=join(none, adv), near_s=join(none, near),
                     clear_m=join(clearance_m(world, cfg, ex, ey), clear), entered_s=join(none, reached))


def paths(world: World, cfg: ScenarioConfig, reach: Pursuers, jn: Junctions, plan_entry: np.ndarray,
          has_plan: np.ndarray) -> Paths:
    """Every junction's leg 2 to its VISIBLE entry points (the plan's junction: centred on `plan_entry` [B] where
    `has_plan`), with leg 1's figures folded in (a path that entered the PA on leg 1 ends there)."""
    B, J, K, NE = world.batch_size, jn.x.shape[1], VISIBLE, ENTRY_BEARINGS
    v_e = F(cfg.evader_speed_max_m_s)
    cx, cy = world.pa_center_m[:, 0].astype(F), world.pa_center_m[:, 1].astype(F)
    r_in = (world.pa_radius_m - ENTRY_INSET_M).astype(F)
    entry_xy = entry_points_m(world, np.broadcast_to(entry_bearings_rad(), (B, NE))).astype(F)   # [B, NE, 2]
    centre = np.round(np.arctan2(jn.y - cy[:, None], jn.x - cx[:, None]) / (2 * np.pi / NE)).astype(np.int64)
    centre[:, -1] = np.where(has_plan, plan_entry, centre[:, -1])
    entry = ((centre[..., None] + (np.arange(K) - K // 2)) % NE).reshape(B, -1)             # [B, C]
    qx = np.take_along_axis(entry_xy[..., 0], entry, axis=1)
    qy = np.take_along_axis(entry_xy[..., 1], entry, axis=1)
    sx, sy = np.repeat(jn.x, K, axis=1), np.repeat(jn.y, K, axis=1)
    dx, dy = qx - sx, qy - sy
    length = np.sqrt(dx * dx + dy * dy)
    ux, uy = dx / np.maximum(length, 1e-6), dy / np.maximum(length, 1e-6)
    ox, oy = sx - cx[:, None], sy - cy[:, None]
    b = ox * ux + oy * uy
    disc = b * b - (ox * ox + oy * oy - (r_in ** 2)[:, None])
    crosses = (disc > 0) & (-b - np.sqrt(np.maximum(disc, 0.0)) < length - 1.0)
    turn = np.abs(wrap_pi(np.arctan2(uy, ux) - np.repeat(jn.heading, K, axis=1))).astype(F)
    speed_up_s = (v_e - np.repeat(jn.speed, K, axis=1)) ** 2 / (2 * F(cfg.accel_max_m_s2) * v_e)
    t_start = (np.repeat(jn.t_s, K, axis=1) + turn / F(cfg.heading_rate_max_rad_s) + speed_up_s).astype(F)
    arrive = t_start + length / v_e
    s_worst = reach.segment_worst(sx, sy, ux, uy, length, float(v_e))                     # [B, C, U]

    def margin_at(s, cols=slice(None), t_max=INF):   # s [B, C', U] on columns `cols` -> per pursuer T_j - t, t
        t = np.minimum(t_start[:, cols, None] + s / v_e, t_max)
        x = sx[:, cols, None] + s * ux[:, cols, None]
        y = sy[:, cols, None] + s * uy[:, cols, None]
        return reach.arrival_own_s(x, y) - t, t

    m_w, t_w = margin_at(s_worst)
    reach_entry = np.take_along_axis(reach.arrival_s(entry_xy[..., 0], entry_xy[..., 1]), entry, axis=1)
    adv = np.minimum((m_w / (t_w + F(TIME_OFFSET_S))).min(axis=-1),
                     (reach_entry - arrive) / (arrive + F(TIME_OFFSET_S)))
    # the near term, on the legs whose junction is within it (no leg 1, the shortest legs 1, the plan's); the turn
    # onto leg 2 is spent at the junction, so it counts up to NEAR_S
    early = np.flatnonzero(np.r_[True, np.tile(np.asarray(LEG1_DURATIONS_S) < NEAR_S, LEG1_HEADINGS), True])
    cols = (early[:, None] * K + np.arange(K)[None]).reshape(-1)
    s_near = np.clip((F(NEAR_S) - t_start[:, cols]) * v_e, 0.0, length[:, cols])
    m_n, _ = margin_at(np.minimum(s_worst[:, cols], s_near[..., None]), cols, F(NEAR_S))
    near = np.full(t_start.shape, INF, F)
    near[:, cols] = np.where(np.repeat(jn.t_s, K, axis=1)[:, cols] < NEAR_S, m_n.min(axis=-1), INF)
    clear = segment_clearance_m(world, cfg, sx, sy, ux, uy, length)

    entered = np.repeat(jn.entered_s, K, axis=1)
    done = entered < INF
    return Paths(entry=entry,
                 advantage=np.minimum(np.repeat(jn.advantage, K, axis=1), np.where(done, INF, adv)),
                 near_s=np.minimum(np.repeat(jn.near_s, K, axis=1), np.where(done, INF, near)),
                 clear_m=np.minimum(np.repeat(jn.clear_m, K, axis=1), np.where(done, INF, clear)),
                 arrive_s=np.where(done, entered, arrive), crosses=crosses & ~done)

"""Scripted baselines behind the policy interface of `sim.policy` (batched, no loop over worlds or UAVs).

`evader` (the scripted enemy): a sampling planner, re-planned every step.
- Rollouts: candidate manoeuvres "turn toward heading h at the full heading rate, then fly straight", for 10
  headings around the current one plus the direct heading to the PA and to the aim point, each at full and at
  minimum speed, over 12 s (finer steps first). Checks use the nearest 3 pursuers and the nearest 3 NFZs.
- Hard constraint: the rollout keeps 5 m clear of every NFZ edge and the battlefield edge (if nothing is feasible,
  the candidate with the least summed violation is taken, which turns it away).
- Threat: the rollout's reach margin, the least distance by which it stays outside the disc an alive pursuer could
  reach by then (capture radius + pursuer max speed x time). Positive: no pursuer can catch it on that manoeuvre.
- Aim: straight at the PA when the whole straight dash to the PA edge has a positive reach margin (a gap is open);
  otherwise a carrot on a stand-off circle (just outside the farthest pursuer's reach from the PA), 0.8 rad round
  from the enemy's bearing toward the widest angular gap between pursuers (the shorter way round; it keeps its
  sense of rotation when the gap is opposite). So it circles the screen faster than the screen can turn, and
  dashes through the first gap that opens. A rollout that enters the PA with positive margin wins outright.
- Score: -time to the aim point + caution x (reward for margin up to 12 m, heavy penalty for negative margin).
  Caution decays from 55% to 90% of the time limit, after which it presses straight for the PA (risky gaps
  included): it never stalls far away.

`pursuers` (the scripted pursuit): a guard ring with short-range interception.
- Guard (`sim.guard`): posts on a circle around the PA, PA radius + (enemy distance - PA radius) x 0.5 / speed ratio, clipped
  to 3..25 m outside the PA edge, 0.37 x speed ratio rad apart (at most 0.6 rad; a full even ring when the team
  would wrap), one post always on the enemy's bearing from the PA. Posts are matched to pursuers by the cyclic
  rotation of their angular order around the PA with the least squared angle error, so neighbours never cross.
- Intercept: a pursuer that can reach a point of the enemy's predicted path (its velocity ray, else its straight
  line to the PA) within 6.5 s / speed ratio goes for the earliest such point, at most half the team at once (the
  earliest); a pursuer within 20 m leads the enemy directly. The rest hold the ring, so a feint opens no gap. The
  window shrinks with the ratio because a faster enemy turns a longer chase into an open gap: with a fixed 6 s
  window the scripted pursuit captured 19% / 22% with 3 / 4 pursuers at ratio 3 (seed 3000), with 6.5 s / ratio
  and 20 m 97% / 99% (docs/RESULTS.md, "Scripted pursuit").
- Safety: heading bent round NFZs (never into one within 9 m of its edge, minimum speed when its current heading
  points into one), kept inside the battlefield, and pushed apart from teammates within 16 m.
Tuned on seeds 7 and 11, the guard spacing and the intercept window on seed 3000 (seeds 1000-1999 are held out for
the reported figures).
"""

from __future__ import annotations

import numpy as np

from sim.config import ScenarioConfig
from sim.frames import velocity_enu, wrap_pi
from sim.guard import guard_posts
from sim.kinematics import turn_then_straight
from sim.policy import steer
from sim.world import World

_NFZ_LOOKAHEAD_M = 25.0      # pursuers start avoiding an NFZ this far from its edge
_EDGE_MARGIN_M = 15.0        # pursuers keep this far inside the battlefield
_NFZ_HARD_M = 9.0            # closer than this to an NFZ edge, pursuers never head into it

# enemy planner
_E_HEADINGS = 10             # relative candidate headings (plus the direct heading to the PA and to the aim point)
_E_T = np.array([0.5, 1.0, 1.5, 2.5, 3.5, 5.0, 6.5, 8.0, 10.0, 12.0], dtype=np.float32)   # rollout times (s)
_E_STEP = np.diff(_E_T, prepend=np.float32(0.0))
_E_HORIZON = len(_E_T)
_E_NEAR = 3                  # nearest pursuers / NFZs the rollouts check


def unit(v: np.ndarray) -> np.ndarray:
    """v [..., 2] scaled to unit length along the last axis (zero vectors stay zero)."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-9)


# ---------------------------------------------------------------------------------------------------------------
# enemy
# ---------------------------------------------------------------------------------------------------------------

def _gap_bearing(world: World, phi_e: np.ndarray) -> np.ndarray:
    """[B] ENU bearing (from the PA) of the middle of the widest angular gap between alive pursuers around the
    PA, discounted by how far round the enemy has to fly to get there."""
    rel = world.pos_m[:, :-1] - world.pa_center_m[:, None]
    alive = world.alive[:, :-1]
    U = rel.shape[1]
    b = np.where(alive, wrap_pi(np.arctan2(rel[..., 1], rel[..., 0]) - phi_e[:, None]), np.inf)
    b = np.sort(b, axis=1)                                                          # alive first, ascending
    n = alive.sum(axis=1)
    idx = np.arange(U)[None]
    nxt_idx = np.where(idx + 1 < n[:, None], idx + 1, 0)
    nxt = np.take_along_axis(b, nxt_idx, axis=1)
    with np.errstate(invalid="ignore"):
        width = np.where(idx + 1 < n[:, None], nxt - b, nxt + 2 * np.pi - b)        # [B, U]
    mid = wrap_pi(np.where(np.isfinite(b), b, 0.0) + np.where(np.isfinite(width), width, 0.0) / 2)
    value = np.where(idx < n[:, None], width - _E["gap_detour"] * np.abs(mid), -np.inf)
    best = np.argmax(value, axis=1)
    gap_mid = np.take_along_axis(mid, best[:, None], axis=1)[:, 0]
    return np.where(n > 0, phi_e + gap_mid, phi_e)


def evader(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """[B, A, 2]: only the last row (the enemy) is meaningful."""
    B = world.batch_size
    f32 = np.float32
    ex, ey = world.pos_m[:, -1, 0].astype(f32), world.pos_m[:, -1, 1].astype(f32)
    h0 = world.heading_rad[:, -1].astype(f32)
    v0 = world.speed_m_s[:, -1].astype(f32)
    pax, pay = world.pa_center_m[:, 0].astype(f32), world.pa_center_m[:, 1].astype(f32)
    pa_r = world.pa_radius_m.astype(f32)
    v_max, v_min = cfg.evader_speed_max_m_s, cfg.evader_speed_min_m_s
    v_p = cfg.pursuer_speed_max_m_s
    w_max = cfg.heading_rate_max_rad_s
    alive = world.alive[:, :-1]
    px = np.where(alive, world.pos_m[:, :-1, 0], 1e7).astype(f32)                   # dead pursuers far away
    py = np.where(alive, world.pos_m[:, :-1, 1], 1e7).astype(f32)
    nfz_r = np.where(world.nfz_present, world.nfz_radius_m, -1e7).astype(f32)
    nx, ny = world.nfz_center_m[..., 0].astype(f32), world.nfz_center_m[..., 1].astype(f32)
    # the rollouts only look at the nearest few pursuers and NFZs (the others cannot matter within the horizon)
    near_p = np.argsort((px - ex[:, None]) ** 2 + (py - ey[:, None]) ** 2, axis=1)[:, :_E_NEAR]
    npx, npy = np.take_along_axis(px, near_p, axis=1), np.take_along_axis(py, near_p, axis=1)
    nfz_edge = np.hypot(nx - ex[:, None], ny - ey[:, None]) - nfz_r
    near_k = np.argsort(nfz_edge, axis=1)[:, :_E_NEAR]
    nnx, nny = np.take_along_axis(nx, near_k, axis=1), np.take_along_axis(ny, near_k, axis=1)
    nnr = np.take_along_axis(nfz_r, near_k, axis=1)

    dx, dy = pax - ex, pay - ey
    D = np.hypot(dx, dy)
    direct = np.arctan2(dy, dx)
    phi_e = np.arctan2(-dy, -dx)                                                     # bearing of the enemy from the PA
    frac = world.step * cfg.dt_s / cfg.time_limit_s                                 # [B] elapsed fraction
    caution = np.clip(1.0 - (frac - _E["press_at"]) / 0.35, 0.0, 1.0)             # [B]

    # --- the long dash: straight to the PA centre, checked against every pursuer all the way to the PA edge
    s = np.linspace(0.0, 1.0, 16, dtype=f32)[1:]                                              # fractions of the way
    run = np.maximum(D - pa_r, 0.0)[:, None] * s                                    # [B, N] metres flown
    qx = ex[:, None] + np.cos(direct)[:, None] * run
    qy = ey[:, None] + np.sin(direct)[:, None] * run
    tq = run / v_max
    reach_q = cfg.capture_radius_m + v_p * np.maximum(tq - _E["lag_s"], 0.0)
    dq = np.hypot(qx[..., None] - px[:, None], qy[..., None] - py[:, None]) - reach_q[..., None]
    dash_margin = dq.min(axis=(1, 2))
    dn = np.hypot(qx[..., None] - nx[:, None], qy[..., None] - ny[:, None]) - nfz_r[:, None]
    dash_clear = dn.min(axis=(1, 2), initial=np.inf) > cfg.danger_dist_m + 4.0
    dash = (dash_margin > _E["dash_margin"] * caution) & dash_clear                 # [B]

    # --- the aim point: the PA when the dash is open, else a stand-off point facing the widest gap
    pd = np.where(alive, np.hypot(px - pax[:, None], py - pay[:, None]), 0.0)
    ring = pd.max(axis=1)
    standoff = np.clip(ring + cfg.capture_radius_m + _E["standoff_s"] * v_p, pa_r + 20.0, 250.0)
    gap = _gap_bearing(world, phi_e)
    # go straight at the PA when not in reach of it anyway, or when it is time to press
    # orbit toward the gap along the stand-off circle (the shorter way round; keep the current sense of rotation
    # when the gap is nearly opposite), aiming a carrot a little ahead on the circle
    to_gap = wrap_pi(gap - phi_e)
    spin = (ex - pax) * np.sin(h0) - (ey - pay) * np.cos(h0)                         # >0: moving counter-clockwise
    sense = np.where(np.abs(to_gap) > _E["keep_sense"], np.where(spin >= 0, 1.0, -1.0), np.sign(to_gap))
    carrot = phi_e + sense * np.minimum(np.where(np.abs(to_gap) > _E["keep_sense"], np.pi, np.abs(to_gap)),
                                        _E["carrot"])
    gx = pax + standoff * np.cos(carrot)
    gy = pay + standoff * np.sin(carrot)
    press = dash | (caution <= 0.0)
    caution = np.maximum(caution, 0.02)
    gx = np.where(press, pax, gx)
    gy = np.where(press, pay, gy)
    to_goal = np.arctan2(gy - ey, gx - ex)

    # --- candidate manoeuvres: turn toward a heading at the full rate, then straight, at full or minimum speed
    rel = np.linspace(-np.pi, np.pi, _E_HEADINGS, endpoint=False, dtype=f32)
    cand_h = np.concatenate([h0[:, None] + rel[None], direct[:, None], to_goal[:, None]], axis=1)  # [B, H]
    H = cand_h.shape[1]
    speeds = np.array([v_max, v_min], dtype=f32)
    S = len(speeds)
    t = _E_T                                   # [T]
    tx, ty = turn_then_straight(ex, ey, h0, v0, cand_h, speeds, t, _E_STEP, cfg.accel_max_m_s2,
                                f32(w_max))                                          # [B, H, S, T]
    C = H * S
    tx, ty = tx.reshape(B, C, -1), ty.reshape(B, C, -1)

    # constraints: NFZ edges and the battlefield edge (more room when the turn is wide)
    need = cfg.danger_dist_m + 3.0
    rn = nnr + need                                                                  # [B, K']
    ddx = tx[..., None] - nnx[:, None, None]
    ddy = ty[..., None] - nny[:, None, None]
    excess = (ddx * ddx + ddy * ddy - (rn * rn)[:, None, None]) / (2 * np.maximum(rn, 1.0))[:, None, None]
    excess = np.where((nnr > 0)[:, None, None], excess, np.inf)                    # ~ metres beyond the margin
    edge = np.minimum(np.minimum(tx, cfg.width_m - tx), np.minimum(ty, cfg.height_m - ty)) - need  # [B, C, T]
    clearance = np.minimum(excess.min(axis=3, initial=np.inf), edge)                 # [B, C, T]
    feasible = (clearance > 0.0).all(axis=2)
    violation = np.maximum(-clearance, 0.0).sum(axis=2)                               # for when nothing is feasible

    # inside the PA?
    ix, iy = tx - pax[:, None, None], ty - pay[:, None, None]
    inside = ix * ix + iy * iy < ((pa_r - 0.5) ** 2)[:, None, None]
    T = _E_HORIZON
    first_in = np.where(inside.any(axis=2), inside.argmax(axis=2), T)              # [B, C]

    # threat: reach margin of every alive pursuer at every rollout point up to the PA
    ddx = tx[..., None] - npx[:, None, None]
    ddy = ty[..., None] - npy[:, None, None]
    d_p = np.sqrt((ddx * ddx + ddy * ddy).min(axis=3))                               # [B, C, T] nearest pursuer
    reach = cfg.capture_radius_m + v_p * np.maximum(t - _E["lag_s"], 0.0)
    margin = d_p - reach                                                             # [B, C, T]
    margin = np.where(np.arange(T)[None, None] <= first_in[..., None], margin, np.inf).min(axis=2)

    # score
    end_x, end_y = tx[:, :, -1], ty[:, :, -1]
    togo = np.hypot(end_x - gx[:, None], end_y - gy[:, None])
    togo = np.where(first_in < T, 0.0, togo)
    cz = caution[:, None]
    score = -togo / v_max
    score = score + cz * _E["w_margin"] * np.minimum(margin, _E["margin_cap"])
    score = score - cz * _E["w_danger"] * np.maximum(-margin, 0.0)
    win = (first_in < T) & (margin > 0)
    score = score + np.where(win, 200.0 - first_in, 0.0)
    score = np.where(feasible, score, -1e6 - violation)
    best = np.argmax(score, axis=1)                                                  # [B]
    rows = np.arange(B)
    heading = np.zeros(world.heading_rad.shape)
    heading[:, -1] = cand_h[rows, best // S]
    speed = np.zeros(world.heading_rad.shape)
    speed[:, -1] = speeds[best % S]
    return steer(world, cfg, heading, speed)


_E = dict(press_at=0.55, lag_s=0.0, dash_margin=2.0, standoff_s=8.0, gap_detour=0.3, w_margin=0.4,
          margin_cap=12.0, w_danger=10.0, keep_sense=2.4, carrot=0.8)


# ---------------------------------------------------------------------------------------------------------------
# pursuit
# ---------------------------------------------------------------------------------------------------------------

def avoid_nfz(world: World, pos: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """Bend a desired unit direction [B, N, 2] at positions [B, N, 2] around nearby NFZs (go round the side the
    desired direction already leans to)."""
    rel = pos[:, :, None, :] - world.nfz_center_m[:, None, :, :]                  # [B, N, K, 2] centre -> uav
    dist = np.linalg.norm(rel, axis=-1)
    edge = dist - world.nfz_radius_m[:, None, :]
    out = rel / np.maximum(dist, 1e-9)[..., None]
    tangent = np.stack([-out[..., 1], out[..., 0]], axis=-1)
    side = np.sign(np.sum(tangent * desired[:, :, None, :], axis=-1, keepdims=True) + 1e-9)
    heading_in = np.sum(-out * desired[:, :, None, :], axis=-1) > 0               # desired points at the NFZ
    weight = np.clip(1.0 - edge / _NFZ_LOOKAHEAD_M, 0.0, 1.0) * world.nfz_present[:, None, :]
    weight = weight * np.where(heading_in, 1.0, 0.3)
    push = (weight[..., None] * (2.0 * side * tangent + out * (1.0 + 2.0 * (edge < 5.0)[..., None]))).sum(axis=2)
    bent = unit(desired + push)
    # close to an edge: drop any component of the heading that points into the NFZ
    inward = np.sum(bent[:, :, None, :] * -out, axis=-1)                             # [B, N, K]
    close = (edge < _NFZ_HARD_M) & world.nfz_present[:, None, :] & (inward > 0)
    bent = bent + (np.where(close, inward + 0.3, 0.0)[..., None] * out).sum(axis=2)
    return unit(bent)


def nfz_brake(world: World, pos: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """[B, N] True where a UAV is near an NFZ edge and its current heading points into it (slow down to turn)."""
    rel = pos[:, :, None, :] - world.nfz_center_m[:, None, :, :]
    dist = np.linalg.norm(rel, axis=-1)
    edge = dist - world.nfz_radius_m[:, None, :]
    out = rel / np.maximum(dist, 1e-9)[..., None]
    fwd = np.stack([np.cos(heading), np.sin(heading)], axis=-1)[:, :, None, :]
    inward = np.sum(fwd * -out, axis=-1)
    return ((edge < _NFZ_HARD_M) & (inward > 0.3) & world.nfz_present[:, None, :]).any(axis=2)


def keep_inside(cfg: ScenarioConfig, pos: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """Bend a desired unit direction [B, N, 2] at positions [B, N, 2] back from the battlefield's edges (pushed
    inward within `_EDGE_MARGIN_M` of an edge)."""
    lo = np.clip((_EDGE_MARGIN_M - pos) / _EDGE_MARGIN_M, 0.0, None)
    hi = np.clip((pos - (np.array([cfg.width_m, cfg.height_m]) - _EDGE_MARGIN_M)) / _EDGE_MARGIN_M, 0.0, None)
    return unit(desired + 3.0 * (lo - hi))


def lead_point(enemy: np.ndarray, enemy_vel: np.ndarray, dist: np.ndarray, cfg: ScenarioConfig) -> np.ndarray:
    """[B, U, 2] ENU point a pursuer `dist` [B, U] metres from the enemy (at `enemy` [B, 2], velocity `enemy_vel`
    [B, 2] m/s) leads it to: the enemy advanced by the time to close at both top speeds."""
    closing = cfg.pursuer_speed_max_m_s + cfg.evader_speed_max_m_s
    return enemy[:, None] + enemy_vel[:, None] * (dist / closing)[..., None]


def pursuers(world: World, cfg: ScenarioConfig, full_ring: bool = False, engage_s_x_ratio: float | None = None,
             close_m: float | None = None) -> np.ndarray:
    """[B, A, 2]: the pursuer rows are meaningful; the last row is zero. The keywords (defaults: `_P`'s) are the
    guarding pursuit's (`policies.guard_ring`): `full_ring` posts all round the PA (`sim.guard.guard_posts`),
    `engage_s_x_ratio` 0 sends nobody to intercept, and only a pursuer within `close_m` of the enemy chases it."""
    engage_s_x_ratio = _P["engage_s_x_ratio"] if engage_s_x_ratio is None else engage_s_x_ratio
    close_m = _P["close_m"] if close_m is None else close_m
    U = world.n_pursuer_slots
    pos = world.pos_m[:, :U]
    alive = world.alive[:, :U]
    enemy = world.pos_m[:, -1]                                                       # [B, 2]
    v_e = cfg.evader_speed_max_m_s
    v_p = cfg.pursuer_speed_max_m_s
    e_vel = velocity_enu(world.speed_m_s[:, -1], world.heading_rad[:, -1])          # [B, 2]
    pa = world.pa_center_m

    # --- guard posts on a ring around the PA (sim.guard), and the team size
    n = alive.sum(axis=1, keepdims=True)                                             # [B, 1]
    nf = np.maximum(n, 1).astype(float)
    post = guard_posts(world, cfg, full_ring)

    # --- intercept: earliest point of the enemy's predicted paths this pursuer reaches first
    t = np.linspace(0.0, _P["horizon_s"], 21, dtype=np.float32)[1:]                  # [T]
    to_pa_dir = unit(pa - enemy)
    pts = enemy[:, None, None] + np.stack([e_vel, v_e * to_pa_dir], axis=1)[:, :, None] * t[None, None, :, None]
    # pts [B, 2 paths, T, 2]; stop each path at the PA (the enemy does not go beyond it)
    dxy = pts[:, :, None].astype(np.float32) - pos[:, None, :, None].astype(np.float32)
    dd = np.sqrt(dxy[..., 0] ** 2 + dxy[..., 1] ** 2)                                # [B, P, U, T]
    ok = dd - cfg.capture_radius_m * _P["cap_frac"] <= v_p * t
    ok &= alive[:, None, :, None]
    can = ok.any(axis=3)                                                             # [B, P, U]
    tfirst = np.where(can, ok.argmax(axis=3), len(t) - 1)                            # [B, P, U]
    ip = np.take_along_axis(pts[:, :, None].repeat(U, axis=2), tfirst[..., None, None].repeat(2, axis=4), axis=3)[:, :, :, 0]
    ip_t = t[tfirst]
    # prefer the velocity path when it can, else the to-PA path
    use_v = can[:, 0]
    intercept = np.where(use_v[..., None], ip[:, 0], ip[:, 1])                       # [B, U, 2]
    icpt_t = np.where(use_v, ip_t[:, 0], ip_t[:, 1])
    can_any = can.any(axis=1)
    dist = np.linalg.norm(enemy[:, None] - pos, axis=-1)                             # [B, U]
    engage_s = engage_s_x_ratio * v_p / v_e                                          # shorter for a faster enemy
    engage = can_any & (icpt_t < engage_s) | (dist < close_m)
    # at most `max_engage` pursuers leave their posts: the ones with the earliest intercept
    order = np.argsort(np.where(engage, icpt_t + dist * 1e-3, np.inf), axis=1, kind="stable")
    erank = np.argsort(order, axis=1, kind="stable")
    max_eng = np.maximum(np.ceil(nf * _P["engage_frac"]), 1)
    engage &= (erank < max_eng) | (dist < close_m)
    lead = np.where((dist < close_m)[..., None], lead_point(enemy, e_vel, dist, cfg), intercept)
    target = np.where(engage[..., None], lead, post)

    to_target = target - pos
    desired = unit(to_target)
    desired = keep_clear_of_mates(pos, alive, desired)
    desired = keep_inside(cfg, pos, avoid_nfz(world, pos, desired))
    heading = np.zeros(world.heading_rad.shape)
    heading[:, :U] = np.arctan2(desired[..., 1], desired[..., 0])
    target_dist = np.linalg.norm(to_target, axis=-1)
    speed = np.zeros(world.heading_rad.shape)
    speed[:, :U] = np.where(engage | (target_dist > 4.0), v_p, cfg.pursuer_speed_min_m_s)
    speed[:, :U] = np.where(nfz_brake(world, pos, world.heading_rad[:, :U]), cfg.pursuer_speed_min_m_s, speed[:, :U])
    actions = steer(world, cfg, heading, speed)
    actions[:, -1] = 0.0
    return actions


def keep_clear_of_mates(pos: np.ndarray, alive: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """[B, U, 2] unit directions `desired` turned away from alive teammates closer than `_P["mate_m"]` (pos [B, U, 2]
    ENU, alive [B, U]): each pushes with weight mate_w x (1 - distance / mate_m)^2."""
    U = pos.shape[1]
    mate = pos[:, :, None, :] - pos[:, None, :, :]
    mate_d = np.linalg.norm(mate, axis=-1)
    mate_w = np.clip(1.0 - mate_d / (_P["mate_m"]), 0.0, 1.0) ** 2 * alive[:, None, :] * alive[:, :, None]
    mate_w = mate_w * (1 - np.eye(U))[None] * _P["mate_w"]
    return unit(desired + (mate_w[..., None] * unit(mate)).sum(axis=2))


_P = dict(horizon_s=30.0, cap_frac=0.8,
          engage_s_x_ratio=6.5, close_m=20.0, engage_frac=0.5, mate_m=16.0, mate_w=3.0)

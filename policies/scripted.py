"""Scripted baselines behind the policy interface of `sim.policy` (batched, no loop over worlds or UAVs).

`evader`: flies at full speed to the PA, steers around NFZs, and turns away from pursuers that are close and
ahead, weighted by how close they are.

`pursuers`: guard-and-intercept. Each pursuer holds a guard post on the enemy's line of approach to the PA,
spread sideways by its slot so the team forms a screen across that line; the post slides out toward the enemy but
never farther from the PA than the enemy could be headed off. A pursuer that can reach the enemy's predicted
position sooner than the enemy reaches the PA leaves its post and intercepts with a lead (the point where the
enemy will be when the pursuer arrives). Both keep clear of NFZs and the battlefield edge.
"""

from __future__ import annotations

import numpy as np

from sim.config import ScenarioConfig
from sim.policy import steer
from sim.world import World

_NFZ_LOOKAHEAD_M = 25.0      # start avoiding an NFZ this far from its edge
_EDGE_MARGIN_M = 15.0        # keep this far inside the battlefield


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-9)


def _avoid_nfz(world: World, pos: np.ndarray, desired: np.ndarray) -> np.ndarray:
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
    return _unit(desired + push)


def _keep_inside(cfg: ScenarioConfig, pos: np.ndarray, desired: np.ndarray) -> np.ndarray:
    lo = np.clip((_EDGE_MARGIN_M - pos) / _EDGE_MARGIN_M, 0.0, None)
    hi = np.clip((pos - (np.array([cfg.width_m, cfg.height_m]) - _EDGE_MARGIN_M)) / _EDGE_MARGIN_M, 0.0, None)
    return _unit(desired + 3.0 * (lo - hi))


def evader(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """[B, A, 2]: only the last row (the enemy) is meaningful."""
    pos = world.pos_m[:, -1:, :]                                                   # [B, 1, 2]
    to_pa = world.pa_center_m[:, None, :] - pos
    desired = _unit(to_pa)
    rel = pos - world.pos_m[:, :-1, :]                                             # [B, U, 2] pursuer -> enemy
    dist = np.linalg.norm(rel, axis=-1)
    threat_range = 60.0
    weight = np.clip(1.0 - dist / threat_range, 0.0, 1.0) ** 2 * world.alive[:, :-1]
    ahead = np.sum(-rel * desired, axis=-1) > -cfg.capture_radius_m               # not yet behind the enemy
    weight = weight * np.where(ahead, 3.0, 1.0)
    away = (weight[..., None] * _unit(rel)).sum(axis=1, keepdims=True)
    desired = _unit(desired + away)
    desired = _keep_inside(cfg, pos, _avoid_nfz(world, pos, desired))
    heading = np.zeros(world.heading_rad.shape)
    heading[:, -1] = np.arctan2(desired[:, 0, 1], desired[:, 0, 0])
    speed = np.full(world.heading_rad.shape, cfg.evader_speed_max_m_s)
    return steer(world, cfg, heading, speed)


def pursuers(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """[B, A, 2]: the pursuer rows are meaningful; the last row is zero."""
    U = world.n_pursuer_slots
    pos = world.pos_m[:, :U]
    enemy = world.pos_m[:, -1:, :]
    v_enemy = cfg.evader_speed_max_m_s
    v_pursuer = cfg.pursuer_speed_max_m_s
    enemy_vel = world.speed_m_s[:, -1:, None] * np.stack(
        [np.cos(world.heading_rad[:, -1:]), np.sin(world.heading_rad[:, -1:])], axis=-1)
    pa = world.pa_center_m[:, None, :]
    threat = enemy - pa
    threat_dist = np.linalg.norm(threat, axis=-1, keepdims=True)                 # [B, 1, 1]
    threat_dir = threat / np.maximum(threat_dist, 1e-9)
    lateral = np.stack([-threat_dir[..., 1], threat_dir[..., 0]], axis=-1)

    # Guard posts: a screen across the approach line, 2 capture radii apart, ordered by slot.
    n = np.maximum(world.n_slots, 1)[:, None]
    slot = np.maximum(world.slot[:, :U], 0)
    spacing = 1.6 * cfg.capture_radius_m
    offset = (slot - (n - 1) / 2.0) * spacing                                      # [B, U]
    guard_r = np.clip(threat_dist * (v_pursuer / (v_pursuer + v_enemy)),
                      cfg.pa_radius_m + 2 * cfg.capture_radius_m, 0.6 * threat_dist + 1.0)
    post = pa + guard_r * threat_dir + offset[..., None] * lateral

    # Intercept: lead the enemy by the time this pursuer needs to get there.
    rel = enemy - pos
    dist = np.linalg.norm(rel, axis=-1)                                             # [B, U]
    t_go = dist / (v_pursuer + 0.5 * v_enemy)
    lead = enemy + enemy_vel * t_go[..., None]
    enemy_eta = np.maximum(threat_dist[..., 0] - cfg.pa_radius_m, 0.0) / v_enemy  # [B, 1]
    engage = (dist < 4.0 * cfg.capture_radius_m) | (dist / v_pursuer < 0.5 * enemy_eta) & (dist < 80.0)
    target = np.where(engage[..., None], lead, post)

    to_target = target - pos
    desired = _unit(to_target)
    # Spread out from teammates that are too close.
    mate = pos[:, :, None, :] - pos[:, None, :, :]
    mate_d = np.linalg.norm(mate, axis=-1)
    mate_w = np.clip(1.0 - mate_d / (2 * cfg.safe_dist_m), 0.0, 1.0) * world.alive[:, None, :U]
    mate_w = mate_w * (1 - np.eye(U))[None]
    desired = _unit(desired + (mate_w[..., None] * _unit(mate)).sum(axis=2))
    desired = _keep_inside(cfg, pos, _avoid_nfz(world, pos, desired))
    heading = np.zeros(world.heading_rad.shape)
    heading[:, :U] = np.arctan2(desired[..., 1], desired[..., 0])
    target_dist = np.linalg.norm(to_target, axis=-1)
    speed = np.zeros(world.heading_rad.shape)
    speed[:, :U] = np.where(engage | (target_dist > 5.0), v_pursuer, cfg.pursuer_speed_min_m_s)
    actions = steer(world, cfg, heading, speed)
    actions[:, -1] = 0.0
    return actions

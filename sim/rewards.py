"""Rewards (sec. 4.3, eq. 24-30), pure functions of the world before and after a step.

Pursuer i (eq. 24): r = c1 r_single + c2 r_all + c3 r_danger + c4 r_bound (+ terminal, not in the paper)
- r_single (eq. 25) = b1 * mean_j |d_ij - d_expect_ij| + b2 * |d_i_tar - d_expect_i_tar|; j runs over i's comms
  neighbours, d_expect_ij is the chord between their slots, d_expect_i_tar the encirclement radius.
- r_all (eq. 26) = b_all * (d_tar - d_tar'), the pursuer's own progress toward the enemy this step.
- r_danger (eq. 27) summed over the other alive pursuers and every NFZ edge: `collision_reward` at or inside
  d_danger, b_danger * (d_safe - d) between d_danger and d_safe.
- r_bound (eq. 28) = `bound_reward` outside the battlefield.
- terminal (project choice): + capture_reward on capture, - breach_reward on breach.
Enemy (eq. 29-30): r = b1 r'_all + b2 r'_danger + b3 r'_bound (+ terminal), r'_all = b_all (d_PA - d_PA'),
r'_danger over pursuers and NFZ edges, terminal + breach_reward on breach, - capture_reward on capture, and
- evader_step_cost every step and + evader_lost_reward when it is lost (both not in the paper, 0 by default).
UAVs not alive before the step earn 0; a UAV lost in the step earns that step's penalties.
"""

from __future__ import annotations

import numpy as np

from sim.config import ScenarioConfig
from sim.derived import derived
from sim.events import Events
from sim.encircle import chord_table
from sim.geometry import Geometry, flat_row_starts
from sim.sensing import comms_neighbours
from sim.world import World


def _goal_distances(before: World, after: World) -> tuple[np.ndarray, np.ndarray]:
    """([B, A] before, [B, A] after): each pursuer's distance to the enemy, the enemy's distance to the PA centre
    (both worlds in one pass)."""
    B = before.batch_size
    pos = np.concatenate((before.pos_m, after.pos_m))                               # [2B, A, 2]
    goal = np.empty(pos.shape)
    goal[:, :-1] = pos[:, -1:]
    pa = goal.reshape(2, B, -1, 2)[:, :, -1]                                         # [2, B, 2] view
    pa[0] = before.pa_center_m
    pa[1] = after.pa_center_m
    pos -= goal
    dist = np.hypot(pos[..., 0], pos[..., 1])
    return dist[:B], dist[B:]


def rewards(before: World, after: World, geom_after: Geometry, events: Events, cfg: ScenarioConfig) -> np.ndarray:
    """[B, A] reward of every UAV for the step from `before` to `after`."""
    U = before.n_pursuer_slots

    # Danger (eq. 27) for everyone at once: pursuers against teammates and NFZ edges, the enemy against pursuers
    # and NFZ edges (one object axis: agents, then NFZs). The pursuer-enemy pair is no danger to the pursuer
    # (coming close is the point).
    pair = geom_after.dist_m
    zone = np.where(pair <= cfg.safe_dist_m, cfg.b_danger_per_m * (cfg.safe_dist_m - pair), 0.0)
    zone[pair <= cfg.danger_dist_m] = cfg.collision_reward
    zone[:, :U, U] = 0.0
    danger = np.add.reduce(zone, 2)                                                       # [B, A]

    # Progress (eq. 26, eq. 30): pursuers toward the enemy, the enemy toward the PA.
    d_before, d_after = _goal_distances(before, after)
    progress = cfg.b_all_per_m * (d_before - d_after)

    # Formation (eq. 25), pursuers only: mean |d_ij - d_expect_ij| over comms neighbours.
    nbr, nbr_ok = comms_neighbours(after, geom_after, cfg)
    if nbr.shape[2]:
        B, A, n_obj = geom_after.dist_m.shape
        d_ij = geom_after.dist_m.reshape(-1)[nbr + flat_row_starts(B, U, A * n_obj, n_obj)]
        slot = before.slot[:, :U]
        gap = np.abs(slot[:, :, None] - before.slot.reshape(-1)[nbr + flat_row_starts(B, 1, A, 0)])
        d_exp = chord_table(cfg, U)[before.n_slots[:, None, None], gap]
        spread = np.add.reduce(np.where(nbr_ok, np.abs(d_ij - d_exp), 0.0), 2) / np.maximum(np.add.reduce(nbr_ok, 2), 1)
    else:
        spread = 0.0
    r_single = cfg.b_neighbour_per_m * spread + cfg.b_target_per_m * np.abs(d_after[:, :U] - cfg.encircle_radius_m)

    weights = _weights(cfg, U)                                                       # [3, A]: progress, danger, bound
    reward = weights[0] * progress + weights[1] * danger + weights[2] * events.out_of_bounds
    reward[:, :U] += cfg.c_single * r_single
    # Terminal (project choice): + capture / - breach for pursuers, the opposite for the enemy.
    if np.logical_or.reduce(events.captured | events.breached, axis=None):
        terminal = events.captured * cfg.capture_reward - events.breached * cfg.breach_reward
        reward += terminal[:, None] * weights[3]
    if cfg.evader_step_cost:
        reward[:, U] -= cfg.evader_step_cost
    if cfg.evader_lost_reward:
        reward[:, U] += events.lost[:, U] * cfg.evader_lost_reward
    earning = before.alive & (before.outcome == 0)[:, None]
    return np.where(earning, reward, 0.0)


def _weights(cfg: ScenarioConfig, U: int) -> np.ndarray:
    """[4, A] per-agent weights of progress, danger, bound reward and terminal sign (read-only, in sim.derived)."""
    cache = derived(cfg).reward_weights
    if U not in cache:
        w = np.empty((4, U + 1))
        w[:, :U] = [[cfg.c_all], [cfg.c_danger], [cfg.c_bound * cfg.bound_reward], [1.0]]
        w[:, U] = [cfg.evader_b_all, cfg.evader_b_danger, cfg.evader_b_bound * cfg.bound_reward, -1.0]
        w.flags.writeable = False
        cache[U] = w
    return cache[U]

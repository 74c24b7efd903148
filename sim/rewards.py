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
r'_danger over pursuers and NFZ edges, terminal + breach_reward on breach, - capture_reward on capture.
UAVs not alive before the step earn 0; a UAV lost in the step earns that step's penalties.
"""

from __future__ import annotations

import numpy as np

from sim.config import ScenarioConfig
from sim.encircle import expected_pair_distance
from sim.events import Events
from sim.geometry import Geometry
from sim.sensing import comms_neighbours
from sim.world import World


def _danger(dist_m: np.ndarray, cfg: ScenarioConfig) -> np.ndarray:
    """Eq. 27 per pair, summed over the last axis (inf distances contribute 0)."""
    zone = np.where(dist_m <= cfg.safe_dist_m, cfg.b_danger_per_m * (cfg.safe_dist_m - dist_m), 0.0)
    zone = np.where(dist_m <= cfg.danger_dist_m, cfg.collision_reward, zone)
    return zone.sum(axis=-1)


def _hypot(v: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("...i,...i->...", v, v))


def _progress_goal(world: World) -> np.ndarray:
    """[B, A, 2]: the enemy's position for pursuers, the PA centre for the enemy."""
    goal = np.empty_like(world.pos_m)
    goal[:, :-1] = world.pos_m[:, -1:]
    goal[:, -1] = world.pa_center_m
    return goal


def rewards(before: World, after: World, geom_after: Geometry, events: Events, cfg: ScenarioConfig) -> np.ndarray:
    """[B, A] reward of every UAV for the step from `before` to `after`."""
    U = before.n_pursuer_slots
    dist = geom_after.agent_dist_m                                                   # [B, A, A] view
    terminal = events.captured * cfg.capture_reward - events.breached * cfg.breach_reward    # [B], pursuers' view

    # Danger (eq. 27) for everyone at once: pursuers against teammates and NFZ edges, the enemy against pursuers
    # and NFZ edges. The pursuer-enemy pair is not a danger to the pursuer (coming close is the point).
    pair = geom_after.dist_m.copy()                                                  # agents, then NFZ edges
    pair[:, :U, U] = np.inf
    danger = _danger(pair, cfg)                                                      # [B, A]

    # Progress (eq. 26, eq. 30): pursuers toward the enemy, the enemy toward the PA.
    d_before = _hypot(before.pos_m - _progress_goal(before))
    d_after = _hypot(after.pos_m - _progress_goal(after))
    progress = cfg.b_all_per_m * (d_before - d_after)
    bound = np.where(events.out_of_bounds, cfg.bound_reward, 0.0)

    # Formation (eq. 25), pursuers only.
    nbr, nbr_ok = comms_neighbours(after, geom_after, cfg)
    if nbr.shape[2]:
        rows = np.arange(before.batch_size)[:, None, None], np.arange(U)[None, :, None]
        d_ij = dist[rows[0], rows[1], nbr]
        d_exp = expected_pair_distance(before, cfg)[rows[0], rows[1], nbr]
        gap = np.where(nbr_ok, np.abs(d_ij - d_exp), 0.0).sum(axis=2) / np.maximum(nbr_ok.sum(axis=2), 1)
    else:
        gap = np.zeros((before.batch_size, U))
    r_single = cfg.b_neighbour_per_m * gap + cfg.b_target_per_m * np.abs(d_after[:, :U] - cfg.encircle_radius_m)

    reward = np.empty_like(progress)
    reward[:, :U] = (cfg.c_single * r_single + cfg.c_all * progress[:, :U] + cfg.c_danger * danger[:, :U]
                     + cfg.c_bound * bound[:, :U] + terminal[:, None])
    reward[:, -1] = (cfg.evader_b_all * progress[:, -1] + cfg.evader_b_danger * danger[:, -1]
                     + cfg.evader_b_bound * bound[:, -1] - terminal)
    earning = before.alive & (before.outcome == 0)[:, None]
    return np.where(earning, reward, 0.0)

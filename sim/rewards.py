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


def rewards(before: World, after: World, geom_after: Geometry, events: Events, cfg: ScenarioConfig) -> np.ndarray:
    """[B, A] reward of every UAV for the step from `before` to `after`."""
    U = before.n_pursuer_slots
    earning = before.alive & (before.outcome == 0)[:, None]
    nfz_dist = geom_after.nfz_edge_dist_m                                            # [B, A, K]
    dist = geom_after.agent_dist_m                                                   # [B, A, A]
    terminal_sign = events.captured.astype(float) * cfg.capture_reward - events.breached * cfg.breach_reward

    # Pursuers.
    d_tar_before = np.hypot(*np.moveaxis(before.pos_m[:, :U] - before.pos_m[:, -1:], -1, 0))
    d_tar_after = np.hypot(*np.moveaxis(after.pos_m[:, :U] - after.pos_m[:, -1:], -1, 0))
    r_all = cfg.b_all_per_m * (d_tar_before - d_tar_after)
    nbr, nbr_ok = comms_neighbours(after, geom_after, cfg)
    if nbr.shape[2]:
        d_ij = np.take_along_axis(dist[:, :U, :U], nbr, axis=2)
        d_exp = np.take_along_axis(expected_pair_distance(before, cfg), nbr, axis=2)
        gap = np.where(nbr_ok, np.abs(d_ij - d_exp), 0.0).sum(axis=2) / np.maximum(nbr_ok.sum(axis=2), 1)
    else:
        gap = np.zeros_like(r_all)
    r_single = cfg.b_neighbour_per_m * gap + cfg.b_target_per_m * np.abs(d_tar_after - cfg.encircle_radius_m)
    r_danger = _danger(dist[:, :U, :U], cfg) + _danger(nfz_dist[:, :U], cfg)
    r_bound = np.where(events.out_of_bounds[:, :U], cfg.bound_reward, 0.0)
    pursuer = (cfg.c_single * r_single + cfg.c_all * r_all + cfg.c_danger * r_danger + cfg.c_bound * r_bound
               + terminal_sign[:, None])

    # The enemy.
    d_pa_before = np.hypot(*(before.pos_m[:, -1] - before.pa_center_m).T)
    d_pa_after = np.hypot(*(after.pos_m[:, -1] - after.pa_center_m).T)
    e_all = cfg.b_all_per_m * (d_pa_before - d_pa_after)
    e_danger = _danger(dist[:, -1, :U], cfg) + _danger(nfz_dist[:, -1], cfg)
    e_bound = np.where(events.out_of_bounds[:, -1], cfg.bound_reward, 0.0)
    evader = cfg.evader_b_all * e_all + cfg.evader_b_danger * e_danger + cfg.evader_b_bound * e_bound - terminal_sign

    reward = np.concatenate([pursuer, evader[:, None]], axis=1)
    return np.where(earning, reward, 0.0)

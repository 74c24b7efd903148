"""Pairwise geometry of a world, computed once per step and shared by sensing, events and rewards."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.world import World


@dataclass(frozen=True)
class Geometry:
    """Distances and ENU bearings between every pair of agents and from every agent to every NFZ edge."""

    agent_dist_m: np.ndarray       # [B, A, A] |pos[j] - pos[i]|; inf on the diagonal and for agents not alive
    agent_bearing_rad: np.ndarray  # [B, A, A] ENU bearing from i to j (atan2(dy, dx))
    nfz_edge_dist_m: np.ndarray    # [B, A, K] |pos - centre| - radius (negative inside); inf for absent NFZs
    nfz_bearing_rad: np.ndarray    # [B, A, K] ENU bearing from agent to NFZ centre (the nearest edge point)


def geometry(world: World) -> Geometry:
    pos = world.pos_m
    delta = pos[:, None, :, :] - pos[:, :, None, :]              # [B, A, A, 2], j - i
    dist = np.hypot(delta[..., 0], delta[..., 1])
    bearing = np.arctan2(delta[..., 1], delta[..., 0])
    n_agents = pos.shape[1]
    invalid = ~(world.alive[:, None, :] & world.alive[:, :, None])
    invalid |= np.eye(n_agents, dtype=bool)[None]
    dist = np.where(invalid, np.inf, dist)

    nfz_delta = world.nfz_center_m[:, None, :, :] - pos[:, :, None, :]  # [B, A, K, 2]
    nfz_dist = np.hypot(nfz_delta[..., 0], nfz_delta[..., 1]) - world.nfz_radius_m[:, None, :]
    nfz_dist = np.where(world.nfz_present[:, None, :], nfz_dist, np.inf)
    nfz_bearing = np.arctan2(nfz_delta[..., 1], nfz_delta[..., 0])
    return Geometry(dist, bearing, nfz_dist, nfz_bearing)


def without_agents(geom: Geometry, gone: np.ndarray) -> Geometry:
    """The same geometry with the agents in `gone` [B, A] removed (their pair distances set to inf)."""
    pair_gone = gone[:, None, :] | gone[:, :, None]
    return Geometry(np.where(pair_gone, np.inf, geom.agent_dist_m), geom.agent_bearing_rad,
                    geom.nfz_edge_dist_m, geom.nfz_bearing_rad)

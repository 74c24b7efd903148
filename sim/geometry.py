"""Pairwise geometry of a world, computed once per step and shared by sensing, events and rewards."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from sim.world import World


@dataclass(frozen=True)
class Geometry:
    """Offsets and distances between every pair of agents and from every agent to every NFZ (ENU, metres).
    Bearings are left to the consumers that need them (atan2 of the offsets), since most pairs never need one."""

    agent_dx_m: np.ndarray         # [B, A, A] x[j] - x[i]
    agent_dy_m: np.ndarray         # [B, A, A] y[j] - y[i]
    agent_dist_m: np.ndarray       # [B, A, A] |pos[j] - pos[i]|; inf on the diagonal and for agents not alive
    nfz_dx_m: np.ndarray           # [B, A, K] centre x - agent x
    nfz_dy_m: np.ndarray           # [B, A, K] centre y - agent y
    nfz_center_dist_m: np.ndarray  # [B, A, K] |centre - pos|
    nfz_edge_dist_m: np.ndarray    # [B, A, K] |pos - centre| - radius (negative inside); inf for absent NFZs


@functools.lru_cache(maxsize=32)
def _eye(n: int) -> np.ndarray:
    eye = np.eye(n, dtype=bool)[None]
    eye.flags.writeable = False
    return eye


def geometry(world: World) -> Geometry:
    x, y = world.pos_m[..., 0], world.pos_m[..., 1]                  # [B, A]
    dx = x[:, None, :] - x[:, :, None]
    dy = y[:, None, :] - y[:, :, None]
    dist = np.sqrt(dx * dx + dy * dy)
    invalid = ~(world.alive[:, None, :] & world.alive[:, :, None])
    invalid |= _eye(world.n_agents)
    dist[invalid] = np.inf

    ndx = world.nfz_center_m[:, None, :, 0] - x[:, :, None]
    ndy = world.nfz_center_m[:, None, :, 1] - y[:, :, None]
    centre_dist = np.sqrt(ndx * ndx + ndy * ndy)
    edge = np.where(world.nfz_present[:, None, :], centre_dist - world.nfz_radius_m[:, None, :], np.inf)
    return Geometry(dx, dy, dist, ndx, ndy, centre_dist, edge)


def without_agents(geom: Geometry, gone: np.ndarray) -> Geometry:
    """The same geometry with the agents in `gone` [B, A] removed (their pair distances set to inf)."""
    pair_gone = gone[:, None, :] | gone[:, :, None]
    return Geometry(geom.agent_dx_m, geom.agent_dy_m, np.where(pair_gone, np.inf, geom.agent_dist_m),
                    geom.nfz_dx_m, geom.nfz_dy_m, geom.nfz_center_dist_m, geom.nfz_edge_dist_m)

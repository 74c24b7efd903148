"""Pairwise geometry of a world, computed once per step and shared by sensing, events and rewards.

Objects around each agent are laid out on one axis: the A agents first, then the K NFZs, so the radar can rank
them all at once. Bearings are left to the consumers that need them, since most pairs never need one.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from sim.world import World


@dataclass(frozen=True)
class Geometry:
    """Offsets and distances from every agent i to every object j (agents 0..A-1, then NFZs), ENU metres."""

    n_agents: int
    dx_m: np.ndarray         # [B, A, A+K] x[j] - x[i] (NFZ: its centre)
    dy_m: np.ndarray         # [B, A, A+K] y[j] - y[i]
    dist_m: np.ndarray       # [B, A, A+K] agents: |pos[j] - pos[i]| (inf on the diagonal and for agents not
                             # alive); NFZs: distance to the edge, |pos - centre| - radius (negative inside,
                             # inf for absent NFZs)
    centre_dist_m: np.ndarray  # [B, A, A+K] distance to the object's centre (agents: same as dist_m)

    @property
    def agent_dist_m(self) -> np.ndarray:
        """[B, A, A] view."""
        return self.dist_m[:, :, :self.n_agents]

    @property
    def nfz_edge_dist_m(self) -> np.ndarray:
        """[B, A, K] view."""
        return self.dist_m[:, :, self.n_agents:]


@functools.lru_cache(maxsize=32)
def _eye(n: int) -> np.ndarray:
    eye = np.eye(n, dtype=bool)[None]
    eye.flags.writeable = False
    return eye


def geometry(world: World) -> Geometry:
    B, A = world.alive.shape
    K = world.nfz_radius_m.shape[1]
    x, y = world.pos_m[..., 0], world.pos_m[..., 1]                  # [B, A]
    dx = np.empty((B, A, A + K))
    dy = np.empty((B, A, A + K))
    np.subtract(x[:, None, :], x[:, :, None], out=dx[:, :, :A])
    np.subtract(y[:, None, :], y[:, :, None], out=dy[:, :, :A])
    np.subtract(world.nfz_center_m[:, None, :, 0], x[:, :, None], out=dx[:, :, A:])
    np.subtract(world.nfz_center_m[:, None, :, 1], y[:, :, None], out=dy[:, :, A:])
    centre = np.sqrt(dx * dx + dy * dy)
    dist = centre.copy()
    invalid = ~(world.alive[:, None, :] & world.alive[:, :, None])
    invalid |= _eye(A)
    agent = dist[:, :, :A]
    agent[invalid] = np.inf
    centre[:, :, :A] = agent
    nfz = dist[:, :, A:]
    nfz -= world.nfz_radius_m[:, None, :]
    nfz[~np.broadcast_to(world.nfz_present[:, None, :], nfz.shape)] = np.inf
    return Geometry(A, dx, dy, dist, centre)


def without_agents(geom: Geometry, gone: np.ndarray) -> Geometry:
    """The same geometry with the agents in `gone` [B, A] removed (their pair distances set to inf)."""
    A = geom.n_agents
    pair_gone = gone[:, None, :] | gone[:, :, None]
    dist = geom.dist_m.copy()
    dist[:, :, :A][pair_gone] = np.inf
    centre = geom.centre_dist_m.copy()
    centre[:, :, :A][pair_gone] = np.inf
    return Geometry(A, geom.dx_m, geom.dy_m, dist, centre)

"""Pairwise geometry of a world, computed once per step and shared by sensing, events and rewards.

Objects around each agent are laid out on one axis: the A agents first, then the K NFZs, so the radar can rank
them all at once. Bearings are left to the consumers that need them, since most pairs never need one.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from sim.frames import wrap_pi
from sim.world import World

_TWO_PI = 2 * np.pi


@dataclass(frozen=True)
class Geometry:
    """Offsets and distances from every agent i to every object j (agents 0..A-1, then NFZs), ENU metres."""

    n_agents: int
    offset_m: np.ndarray     # [2, B, A, A+K] (x, y)[j] - (x, y)[i] (NFZ: its centre)
    dist_m: np.ndarray       # [B, A, A+K] agents: |pos[j] - pos[i]| (inf on the diagonal and for agents not
                             # alive); NFZs: distance to the edge, |pos - centre| - radius (negative inside,
                             # inf for absent NFZs)
    centre_dist_m: np.ndarray  # [B, A, A+K] distance to the object's centre (agents: same as dist_m)

    @property
    def dx_m(self) -> np.ndarray:
        """[B, A, A+K] view: x[j] - x[i]."""
        return self.offset_m[0]

    @property
    def dy_m(self) -> np.ndarray:
        """[B, A, A+K] view: y[j] - y[i]."""
        return self.offset_m[1]

    @property
    def agent_dist_m(self) -> np.ndarray:
        """[B, A, A] view."""
        return self.dist_m[:, :, :self.n_agents]

    @property
    def nfz_edge_dist_m(self) -> np.ndarray:
        """[B, A, K] view."""
        return self.dist_m[:, :, self.n_agents:]


def wrap_pi_fast(angle_rad: np.ndarray) -> np.ndarray:
    """`sim.frames.wrap_pi` of an array, bit for bit, without the slow floating-point remainder on large arrays.

    For angles in [-3 pi, 3 pi) the remainder of angle + pi by 2 pi is angle + pi plus one of 2 pi, 0, -2 pi; the
    branch is picked by comparison and the sum rounds exactly as the remainder's does. Small arrays (where the
    extra calls cost more than they save) and anything outside that range go through `wrap_pi`.
    """
    if angle_rad.size < 64:
        return (angle_rad + np.pi) % _TWO_PI - np.pi      # wrap_pi's own formula
    a = angle_rad + np.pi
    if not np.logical_and.reduce(np.abs(a - np.pi) < 3 * np.pi, axis=None):  # also catches NaN and inf
        return wrap_pi(angle_rad)
    shift = np.subtract(a < 0.0, a >= _TWO_PI, dtype=np.float64)                  # +1, 0, -1
    shift *= _TWO_PI
    a += shift
    a -= np.pi
    return a


@functools.lru_cache(maxsize=64)
def flat_row_starts(B: int, U: int, world_stride: int, row_stride: int) -> np.ndarray:
    """[B, U, 1] int64 flat offsets b * world_stride + i * row_stride (read-only, cached): added to per-row indices
    [B, U, k] they index the flattened array, one gather instead of fancy indexing on three axes."""
    starts = (np.arange(B, dtype=np.int64)[:, None] * world_stride
              + np.arange(U, dtype=np.int64)[None, :] * row_stride)[:, :, None]
    starts.flags.writeable = False
    return starts


@functools.lru_cache(maxsize=32)
def _off_diagonal(n: int) -> np.ndarray:
    """[1, n, n] bool, False on the diagonal (read-only)."""
    mask = ~np.eye(n, dtype=bool)[None]
    mask.flags.writeable = False
    return mask


def geometry(world: World) -> Geometry:
    B, A = world.alive.shape
    K = world.nfz_radius_m.shape[1]
    pos = world.pos_m.transpose(2, 0, 1)                                             # [2, B, A] (x, y)
    objects = np.concatenate((world.pos_m, world.nfz_center_m), axis=1).transpose(2, 0, 1)  # [2, B, A+K]
    # (broadcasts with the x/y axis first: numpy's inner loop then runs over objects, not over a pair)
    offset = np.empty((2, B, A, A + K))                                              # C order: dx, dy blocks
    np.subtract(objects[:, :, None, :], pos[..., None], out=offset)
    square = offset * offset
    centre = np.add(square[0], square[1])                                            # dx*dx + dy*dy
    np.sqrt(centre, out=centre)
    # agent pairs: inf on the diagonal and where either agent is not alive (added: x + 0 is x, x + inf is inf)
    pair_ok = world.alive[:, None, :] & world.alive[:, :, None]
    pair_ok &= _off_diagonal(A)
    centre[:, :, :A] += np.where(pair_ok, 0.0, np.inf)
    # NFZs: distance to the edge, inf for absent ones (x - (-inf) is inf); agents: x - 0 is x
    radius = np.zeros((B, 1, A + K))
    np.copyto(radius[:, 0, A:], world.nfz_radius_m)
    radius[:, 0, A:][~world.nfz_present] = -np.inf
    dist = centre - radius
    return Geometry(A, offset, dist, centre)


def without_agents(geom: Geometry, gone: np.ndarray) -> Geometry:
    """The same geometry with the agents in `gone` [B, A] removed (their pair distances set to inf)."""
    A = geom.n_agents
    pair_gone = np.where(gone[:, None, :] | gone[:, :, None], np.inf, 0.0)
    dist = geom.dist_m.copy()
    dist[:, :, :A] += pair_gone
    centre = geom.centre_dist_m.copy()
    centre[:, :, :A] += pair_gone
    return Geometry(A, geom.offset_m, dist, centre)

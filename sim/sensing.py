"""Radar fan and comms neighbours, from the shared `Geometry`.

Radar (sec. 2.2): a forward fan of half-angle `radar_half_angle_rad` about the UAV's heading and range
`radar_range_m`. It sees other alive UAVs (pursuers see teammates and the enemy; the enemy sees pursuers) and NFZ
edges. An NFZ is seen at its nearest edge point: distance |p - c| - r, along the bearing to its centre, and only if
that point is inside the fan. The `radar_max_tracks` nearest seen objects are tracked; the rest of the 5 slots are
zeros (the paper's padding).

Comms: a pursuer hears up to `comm_max_neighbours` nearest alive teammates within `comm_range_m`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.config import ScenarioConfig
from sim.geometry import Geometry, flat_row_starts
from sim.world import World

N_TRACK_SLOTS = 5


@dataclass(frozen=True)
class RadarTracks:
    dist_m: np.ndarray       # [B, A, 5] distance to each tracked object, nearest first; 0 where empty
    bearing_rad: np.ndarray  # [B, A, 5] relative bearing beta = alpha - phi (heading minus bearing); 0 where empty
    valid: np.ndarray        # [B, A, 5] bool, slot holds a track
    is_nfz: np.ndarray       # [B, A, 5] bool, the track is an NFZ edge (else a UAV)


def radar(world: World, geom: Geometry, cfg: ScenarioConfig) -> RadarTracks:
    B, n_agents = world.alive.shape
    n_obj = geom.dist_m.shape[2]
    hx = np.cos(world.heading_rad)[:, :, None]                                                     # [B, A, 1]
    hy = np.sin(world.heading_rad)[:, :, None]
    dx, dy = geom.offset_m                                                                         # [B, A, A+K]
    forward = dx * hx
    forward += dy * hy
    # Inside the fan: the angle off the nose is at most the half-angle, i.e. cos(off) >= cos(half). An NFZ is
    # seen at its nearest edge point, which lies along the bearing to its centre.
    seen = forward >= geom.centre_dist_m * np.cos(cfg.radar_half_angle_rad)
    seen &= geom.dist_m <= cfg.radar_range_m
    seen &= world.alive[:, :, None]
    key = np.where(seen, geom.dist_m, np.inf)
    n_keep = min(cfg.radar_max_tracks, N_TRACK_SLOTS, n_obj)
    order = key.argsort(axis=2, kind="stable")[:, :, :n_keep]
    flat = order + flat_row_starts(B, n_agents, n_agents * n_obj, n_obj)                       # into [B*A*(A+K)]
    d = key.reshape(-1)[flat]
    valid = d < np.inf
    ox, oy = dx.reshape(-1)[flat], dy.reshape(-1)[flat]                                            # [B, A, n]
    # beta = alpha - phi: the angle of the object's offset in the body frame, negated (positive to the right);
    # ox * hy - oy * hx = -(h x d)
    b = np.arctan2(ox * hy - oy * hx, forward.reshape(-1)[flat])
    b *= valid
    d = np.where(valid, d, 0.0)
    np.maximum(d, 0.0, out=d)
    is_nfz = order >= n_agents
    is_nfz &= valid
    if n_keep < N_TRACK_SLOTS:  # fewer trackable objects (or tracks) than slots: pad with zeros
        pad = [(0, 0), (0, 0), (0, N_TRACK_SLOTS - n_keep)]
        d, b, valid, is_nfz = (np.pad(x, pad) for x in (d, b, valid, is_nfz))
    return RadarTracks(d, b, valid, is_nfz)


def comms_neighbours(world: World, geom: Geometry, cfg: ScenarioConfig) -> tuple[np.ndarray, np.ndarray]:
    """([B, U, M] teammate index, [B, U, M] bool valid): each pursuer's nearest alive teammates in comms range,
    M = comm_max_neighbours (at most U - 1)."""
    U = world.n_pursuer_slots
    m = min(cfg.comm_max_neighbours, max(U - 1, 0))
    dist = geom.dist_m[:, :U, :U]
    key = np.where(dist <= cfg.comm_range_m, dist, np.inf)
    order = key.argsort(axis=2, kind="stable")[:, :, :m]
    B = key.shape[0]
    valid = key.reshape(-1)[order + flat_row_starts(B, U, U * U, U)] < np.inf
    return order, valid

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
from sim.frames import wrap_pi
from sim.geometry import Geometry
from sim.world import World

N_TRACK_SLOTS = 5


@dataclass(frozen=True)
class RadarTracks:
    dist_m: np.ndarray       # [B, A, 5] distance to each tracked object, nearest first; 0 where empty
    bearing_rad: np.ndarray  # [B, A, 5] relative bearing beta = alpha - phi (heading minus bearing); 0 where empty
    valid: np.ndarray        # [B, A, 5] bool, slot holds a track
    is_nfz: np.ndarray       # [B, A, 5] bool, the track is an NFZ edge (else a UAV)


def radar(world: World, geom: Geometry, cfg: ScenarioConfig) -> RadarTracks:
    heading = world.heading_rad[:, :, None]
    dist = np.concatenate([geom.agent_dist_m, np.maximum(geom.nfz_edge_dist_m, 0.0)], axis=2)     # [B, A, A+K]
    bearing = np.concatenate([geom.agent_bearing_rad, geom.nfz_bearing_rad], axis=2)
    off_nose = wrap_pi(bearing - heading)
    seen = (dist <= cfg.radar_range_m) & (np.abs(off_nose) <= cfg.radar_half_angle_rad)
    seen &= world.alive[:, :, None]
    n_agents = world.n_agents
    key = np.where(seen, dist, np.inf)
    n_keep = min(cfg.radar_max_tracks, N_TRACK_SLOTS, key.shape[2])
    order = np.argsort(key, axis=2, kind="stable")[:, :, :n_keep]
    d = np.take_along_axis(key, order, axis=2)
    rel = -np.take_along_axis(off_nose, order, axis=2)   # beta = alpha - phi
    valid = np.isfinite(d)
    out_d = np.zeros(d.shape[:2] + (N_TRACK_SLOTS,))
    out_b = np.zeros_like(out_d)
    out_valid = np.zeros(out_d.shape, bool)
    out_nfz = np.zeros(out_d.shape, bool)
    out_d[:, :, :n_keep] = np.where(valid, d, 0.0)
    out_b[:, :, :n_keep] = np.where(valid, rel, 0.0)
    out_valid[:, :, :n_keep] = valid
    out_nfz[:, :, :n_keep] = valid & (order >= n_agents)
    return RadarTracks(out_d, out_b, out_valid, out_nfz)


def comms_neighbours(world: World, geom: Geometry, cfg: ScenarioConfig) -> tuple[np.ndarray, np.ndarray]:
    """([B, U, M] teammate index, [B, U, M] bool valid): each pursuer's nearest alive teammates in comms range,
    M = comm_max_neighbours (at most U - 1)."""
    U = world.n_pursuer_slots
    m = min(cfg.comm_max_neighbours, max(U - 1, 0))
    dist = geom.agent_dist_m[:, :U, :U]
    key = np.where(dist <= cfg.comm_range_m, dist, np.inf)
    order = np.argsort(key, axis=2, kind="stable")[:, :, :m]
    valid = np.isfinite(np.take_along_axis(key, order, axis=2))
    return order, valid

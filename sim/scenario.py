"""Scenario generation: reproducible worlds from a `np.random.Generator`, with no overlaps.

- The PA centre is uniform in a `pa_region_m` square at the battlefield centre.
- Pursuers start within `pursuer_spawn_radius_m` of the PA centre, outside the PA, spread around it (evenly spaced
  bearings with jitter, so two pursuers start at least about 18 m apart), random headings, minimum speed.
- The enemy starts inside the battlefield (10 m margin) at least `evader_spawn_min_dist_m` from the PA centre,
  heading at the PA, at its minimum speed.
- NFZs: centres inside the battlefield, disjoint from each other, from the PA (plus `spawn_clearance_m`) and from
  every spawn point (plus `spawn_clearance_m`). Drawn by rejection from 64 candidates each; if none fits (only in
  crowded configs) that NFZ is left out and `nfz_present` says so.
- A fixed layout (`cfg.layout`, sim.layout) puts its parts in place through the hooks of `sim.layout_sample`,
  which keep every draw above; with no layout the code below runs as it always has (the same random stream).
"""

from __future__ import annotations

import numpy as np

from sim.config import ScenarioConfig
from sim import layout_sample
from sim.encircle import assign_slots
from sim.world import Outcome, World

_CANDIDATES = 64
_EDGE_MARGIN_M = 10.0


def sample_worlds(cfg: ScenarioConfig, rng: np.random.Generator, batch_size: int) -> World:
    """`batch_size` new worlds in `cfg.n_pursuer_slots` slots, each with rand(n_pursuers_min, n_pursuers_max)
    pursuers; a fixed team (min = max, `cfg.with_team_size`) takes nothing from the stream for its size."""
    B, U, K = batch_size, cfg.n_pursuer_slots, cfg.n_nfz
    A = U + 1
    n_per_world = rng.integers(cfg.n_pursuers_min, cfg.n_pursuers_max + 1, size=B)

    centre = np.array([cfg.width_m / 2, cfg.height_m / 2])
    pa = centre + (rng.random((B, 2)) - 0.5) * cfg.pa_region_m
    layout = cfg.layout
    if layout is not None:
        pa = layout_sample.pa_centres(layout, cfg, rng, pa)

    # Pursuers: bearings 2*pi*k/n apart with +-pi/(4n) jitter, radii between the PA edge and the spawn radius.
    present = np.arange(U)[None, :] < n_per_world[:, None]                       # [B, U]
    n = n_per_world[:, None]
    base = rng.random((B, 1)) * 2 * np.pi
    jitter = (rng.random((B, U)) - 0.5) * (np.pi / (2 * n))
    bearing = base + 2 * np.pi * np.arange(U)[None] / n + jitter
    r_lo = cfg.pa_radius_m + 5.0
    r_hi = max(cfg.pursuer_spawn_radius_m, r_lo)
    radius = r_lo + rng.random((B, U)) * (r_hi - r_lo)
    pursuer_pos = pa[:, None, :] + radius[..., None] * np.stack([np.cos(bearing), np.sin(bearing)], axis=-1)
    pursuer_heading = rng.random((B, U)) * 2 * np.pi - np.pi
    if layout is not None:
        pursuer_pos, pursuer_heading = layout_sample.pursuer_starts(layout, cfg, rng, pa, pursuer_pos,
                                                                    pursuer_heading, present)

    if layout is None:
        evader_pos = _sample_evader(cfg, rng, pa)
    else:
        evader_pos = layout_sample.enemy_starts(layout, cfg, rng, pa, _sample_evader)
    to_pa = pa - evader_pos
    evader_heading = np.arctan2(to_pa[:, 1], to_pa[:, 0])

    pos = np.concatenate([pursuer_pos, evader_pos[:, None, :]], axis=1)
    heading = np.concatenate([pursuer_heading, evader_heading[:, None]], axis=1)
    present_all = np.concatenate([present, np.ones((B, 1), bool)], axis=1)
    pos = np.where(present_all[..., None], pos, 0.0)
    heading = np.where(present_all, heading, 0.0)
    speed = np.full((B, A), cfg.pursuer_speed_min_m_s)
    speed[:, -1] = cfg.evader_speed_min_m_s
    speed = np.where(present_all, speed, 0.0)

    fixed_nfz = layout.nfz if layout is not None else ()
    nfz_center, nfz_radius, nfz_present = _sample_nfz(cfg, rng, pa, pos, present_all, K, fixed_nfz)
    world = World(
        pos_m=pos, speed_m_s=speed, heading_rad=heading, alive=present_all.copy(), present=present_all,
        slot=np.full((B, A), -1, dtype=np.int64), n_slots=np.zeros(B, dtype=np.int64),
        pa_center_m=pa, pa_radius_m=np.full(B, cfg.pa_radius_m),
        nfz_center_m=nfz_center, nfz_radius_m=nfz_radius, nfz_present=nfz_present,
        step=np.zeros(B, dtype=np.int64), outcome=np.full(B, Outcome.RUNNING, dtype=np.int8),
    )
    return assign_slots(world)


def _sample_evader(cfg: ScenarioConfig, rng: np.random.Generator, pa: np.ndarray, keep_out=None) -> np.ndarray:
    """[B, 2] enemy starts; `keep_out`: a Layout whose fixed NFZs the start keeps clear of (None: no check)."""
    B = pa.shape[0]
    lo = np.array([_EDGE_MARGIN_M, _EDGE_MARGIN_M])
    hi = np.array([cfg.width_m - _EDGE_MARGIN_M, cfg.height_m - _EDGE_MARGIN_M])
    cand = lo + rng.random((B, _CANDIDATES, 2)) * (hi - lo)
    dist = np.linalg.norm(cand - pa[:, None, :], axis=-1)
    ok = dist >= cfg.evader_spawn_min_dist_m
    if keep_out is not None:
        from sim.layout import usable_starts
        ok &= usable_starts(cand, keep_out, cfg, margin_m=0.0)
    first = np.argmax(ok, axis=1)
    chosen = cand[np.arange(B), first]
    # No candidate far enough (rare): take the battlefield corner farthest from the PA, pulled in by the margin.
    corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [lo[0], hi[1]], [hi[0], hi[1]]])
    far = corners[np.argmax(np.linalg.norm(corners[None] - pa[:, None], axis=-1), axis=1)]
    return np.where(ok.any(axis=1)[:, None], chosen, far)


def _sample_nfz(cfg, rng, pa, pos, present, K, fixed=()):
    """NFZ slots; slot k < len(fixed) holds the fixed NFZ k (its candidates are drawn all the same, to keep the
    stream of the drawn ones), the others are drawn clear of everything placed before them."""
    B = pa.shape[0]
    centers = np.zeros((B, K, 2))
    radii = np.zeros((B, K))
    placed = np.zeros((B, K), bool)
    for k in range(K):  # a loop over NFZs at reset only, never over worlds
        r = cfg.nfz_radius_min_m + rng.random((B, _CANDIDATES)) * (cfg.nfz_radius_max_m - cfg.nfz_radius_min_m)
        lo = r[..., None]
        span = np.array([cfg.width_m, cfg.height_m]) - 2 * lo
        c = lo + rng.random((B, _CANDIDATES, 2)) * np.maximum(span, 0.0)
        clear = cfg.spawn_clearance_m
        ok = np.linalg.norm(c - pa[:, None], axis=-1) >= cfg.pa_radius_m + r + clear
        d_uav = np.linalg.norm(c[:, :, None, :] - pos[:, None, :, :], axis=-1)          # [B, C, A]
        ok &= np.all((d_uav >= (r + clear)[..., None]) | ~present[:, None, :], axis=-1)
        if k:
            d_nfz = np.linalg.norm(c[:, :, None, :] - centers[:, None, :k, :], axis=-1)  # [B, C, k]
            ok &= np.all((d_nfz >= r[..., None] + radii[:, None, :k]) | ~placed[:, None, :k], axis=-1)
        if k < len(fixed):
            centers[:, k], radii[:, k], placed[:, k] = fixed[k].center_m, fixed[k].radius_m, True
            continue
        first = np.argmax(ok, axis=1)
        rows = np.arange(B)
        placed[:, k] = ok.any(axis=1)
        centers[:, k] = np.where(placed[:, k, None], c[rows, first], 0.0)
        radii[:, k] = np.where(placed[:, k], r[rows, first], 0.0)
    return centers, radii, placed


def reset_where(world: World, mask: np.ndarray, cfg: ScenarioConfig, rng: np.random.Generator) -> World:
    """Replace the worlds where `mask` [B] is True by fresh ones; the others are untouched.

    Fresh worlds are drawn for the masked rows only, so the RNG stream depends on how many are reset.
    """
    mask = np.asarray(mask, dtype=bool)
    count = int(mask.sum())
    if count == 0:
        return world
    fresh = sample_worlds(cfg, rng, count)
    fields = {}
    for name in World.__dataclass_fields__:
        old = getattr(world, name).copy()
        old[mask] = getattr(fresh, name)
        fields[name] = old
    return World(**fields)

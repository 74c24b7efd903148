"""Drawing worlds around a fixed layout: the hooks `sim.scenario.sample_worlds` calls when the scenario has one.

Each hook keeps the random draws of the layout-free code (same calls, same shapes, same order) and then puts the
fixed parts in place, so the parts a layout leaves out are drawn from the same stream as without it (the team
size of episode i, say, does not change when a file fixes the PA). Draws a layout adds (redrawing a random PA or
pursuer start that fell into a fixed NFZ) come after those and only when the layout has NFZs. Frame: ENU metres.
"""

from __future__ import annotations

import numpy as np

from sim.layout import Layout, sector_points, usable_starts

_REDRAWS = 64


def pa_centres(layout: Layout, cfg, rng: np.random.Generator, drawn: np.ndarray) -> np.ndarray:
    """[B, 2] PA centres: the fixed one, else the drawn ones, redrawn in the PA region where they overlap a fixed
    NFZ (plus spawn_clearance_m)."""
    if layout.pa_center_m is not None:
        return np.broadcast_to(np.asarray(layout.pa_center_m, float), drawn.shape).copy()
    if not layout.nfz:
        return drawn
    centre = np.array([cfg.width_m / 2, cfg.height_m / 2])
    cand = centre + (rng.random((drawn.shape[0], _REDRAWS, 2)) - 0.5) * cfg.pa_region_m
    return _first_clear(drawn, cand, layout, cfg, extra_m=cfg.pa_radius_m)


def pursuer_starts(layout: Layout, cfg, rng: np.random.Generator, pa: np.ndarray, pos: np.ndarray,
                   heading: np.ndarray, present: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """[B, U, 2] positions and [B, U] headings: slot i < len(layout.pursuers) at its fixed start (and heading, when
    given), the other slots as drawn, redrawn in the spawn ring where they fall in a fixed NFZ or beside a fixed
    start."""
    pos, heading = pos.copy(), heading.copy()
    m = min(len(layout.pursuers), pos.shape[1])
    for i, s in enumerate(layout.pursuers[:m]):
        pos[:, i] = s.pos_m
        if s.heading_deg is not None:
            heading[:, i] = np.radians(s.heading_deg)
    if not layout.nfz and not m:
        return pos, heading
    B, U = pos.shape[:2]
    r_lo = cfg.pa_radius_m + 5.0
    r_hi = max(cfg.pursuer_spawn_radius_m, r_lo)
    u = rng.random((B, U, _REDRAWS, 2))
    bearing, radius = u[..., 0] * 2 * np.pi, r_lo + u[..., 1] * (r_hi - r_lo)
    cand = pa[:, None, None, :] + radius[..., None] * np.stack([np.cos(bearing), np.sin(bearing)], axis=-1)
    fixed = np.array([s.pos_m for s in layout.pursuers[:m]]).reshape(-1, 2)
    for j in range(m, U):
        pos[:, j] = _first_clear(pos[:, j], cand[:, j], layout, cfg, extra_m=0.0, avoid_m=fixed,
                                 avoid_dist_m=2 * cfg.safe_dist_m)
    return np.where(present[..., None], pos, 0.0), heading


def enemy_starts(layout: Layout, cfg, rng: np.random.Generator, pa: np.ndarray, sample_free) -> np.ndarray:
    """[B, 2] enemy starts: the fixed point, a point of the sector, or `sample_free(cfg, rng, pa, keep_out)` (the
    layout-free draw, kept clear of the fixed NFZs). Each way draws the same [B, 64, 2] uniforms."""
    B = pa.shape[0]
    if layout.enemy_pos_m is None and layout.enemy_sector is None:
        return sample_free(cfg, rng, pa, layout if layout.nfz else None)
    u = rng.random((B, _REDRAWS, 2))
    if layout.enemy_pos_m is not None:
        return np.broadcast_to(np.asarray(layout.enemy_pos_m, float), (B, 2)).copy()
    cand = sector_points(layout.enemy_sector, pa, u)
    ok = usable_starts(cand, layout, cfg, margin_m=10.0)
    chosen = cand[np.arange(B), np.argmax(ok, axis=1)]
    # none usable (a drawn PA put the sector off the map): the sector's middle, pulled into the battlefield
    middle = sector_points(layout.enemy_sector, pa, np.full((B, 1, 2), 0.5))[:, 0]
    middle = np.clip(middle, 10.0, [cfg.width_m - 10.0, cfg.height_m - 10.0])
    return np.where(ok.any(axis=1)[:, None], chosen, middle)


def _first_clear(drawn: np.ndarray, cand: np.ndarray, layout: Layout, cfg, extra_m: float,
                 avoid_m: np.ndarray | None = None, avoid_dist_m: float = 0.0) -> np.ndarray:
    """[B, 2] `drawn` where it is clear, else the first clear one of `cand` [B, C, 2] (else `drawn` as it is).
    Clear: `extra_m` plus spawn_clearance_m outside every fixed NFZ, and `avoid_dist_m` from each of `avoid_m`."""
    def clear(p):
        ok = np.ones(p.shape[:-1], bool)
        for c in layout.nfz:
            ok &= np.linalg.norm(p - np.asarray(c.center_m), axis=-1) >= c.radius_m + cfg.spawn_clearance_m + extra_m
        if avoid_m is not None:
            for a in avoid_m:
                ok &= np.linalg.norm(p - a, axis=-1) >= avoid_dist_m
        return ok

    good, ok = clear(drawn), clear(cand)
    pick = cand[np.arange(len(cand)), np.argmax(ok, axis=1)]
    use = ~good & ok.any(axis=1)
    return np.where(use[:, None], pick, drawn)

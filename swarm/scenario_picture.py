"""`swarm scenario show`: what a scenario fixes and what it draws, as text and as a picture of the site.

The picture (matplotlib, Agg; ENU metres, x east, y north) draws the fixed parts solid and the random parts as the
regions they are drawn from, with faint dots where 40 sampled episodes put them (what the sampler really does).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sim.config import ScenarioConfig
from sim.layout import Layout

PURSUER, ENEMY, PA, NFZ = "#1f77b4", "#d62728", "#2ca02c", "#7f7f7f"
SAMPLES = 40
NFZ_EPISODES = 8        # drawn NFZs of more episodes than this cover the picture


def describe(cfg: ScenarioConfig) -> list[str]:
    """Lines: each fixed item with its values, then each part drawn at random and from where."""
    lay = cfg.layout or Layout()
    lines = [f"battlefield {cfg.width_m:g} x {cfg.height_m:g} m (ENU: x east, y north, origin south-west corner)"]
    if lay.home_deg is not None:
        lines.append(f"home (south-west corner) lat {lay.home_deg[0]:.7f}, lon {lay.home_deg[1]:.7f} deg")
    fixed, drawn = [], []
    if lay.pa_center_m is not None:
        fixed.append(f"PA at {_xy(lay.pa_center_m)}{_geo(lay, lay.pa_center_m)}, radius {cfg.pa_radius_m:g} m")
    else:
        drawn.append(f"PA centre: uniform in the {cfg.pa_region_m:g} m square at the battlefield centre "
                     f"(radius {cfg.pa_radius_m:g} m)")
    for i, c in enumerate(lay.nfz):
        fixed.append(f"NFZ {i} at {_xy(c.center_m)}{_geo(lay, c.center_m)}, radius {c.radius_m:g} m")
    if cfg.n_nfz > len(lay.nfz):
        drawn.append(f"{cfg.n_nfz - len(lay.nfz)} NFZ(s): radius {cfg.nfz_radius_min_m:g}-{cfg.nfz_radius_max_m:g} m, "
                     f"anywhere clear of the PA, the starts and each other")
    for i, s in enumerate(lay.pursuers):
        heading = "heading drawn" if s.heading_deg is None else f"heading {s.heading_deg:g} deg (CCW from east)"
        fixed.append(f"pursuer {i} starts at {_xy(s.pos_m)}{_geo(lay, s.pos_m)}, {heading}")
    team = (f"{cfg.n_pursuers_min}" if cfg.n_pursuers_min == cfg.n_pursuers_max
            else f"{cfg.n_pursuers_min}..{cfg.n_pursuers_max} (drawn per episode)")
    rest = f"starts of pursuers {len(lay.pursuers)} and up" if lay.pursuers else "pursuer starts"
    if len(lay.pursuers) >= cfg.n_pursuers_max:
        drawn.append(f"team size {team}; every start fixed")
    else:
        drawn.append(f"team size {team}; {rest}: {cfg.pa_radius_m + 5:g}-"
                     f"{max(cfg.pursuer_spawn_radius_m, cfg.pa_radius_m + 5):g} m from the PA centre, spread around "
                     f"it, random headings")
    if lay.enemy_pos_m is not None:
        fixed.append(f"enemy starts at {_xy(lay.enemy_pos_m)}{_geo(lay, lay.enemy_pos_m)}, heading at the PA")
    elif lay.enemy_sector is not None:
        s = lay.enemy_sector
        drawn.append(f"enemy start: bearing {s.bearing_deg[0]:g}-{s.bearing_deg[1]:g} deg (CCW from east) and "
                     f"{s.distance_m[0]:g}-{s.distance_m[1]:g} m from the PA centre, heading at the PA")
    else:
        drawn.append(f"enemy start: anywhere at least {cfg.evader_spawn_min_dist_m:g} m from the PA centre, "
                     f"heading at the PA")
    return (lines + ["fixed:"] + [f"  {x}" for x in fixed or ["nothing (no [layout])"]]
            + ["drawn at random from the episode's seed:"] + [f"  {x}" for x in drawn])


def save_picture(path: Path, cfg: ScenarioConfig, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle, Wedge

    from sim.evaluate import episode_worlds

    lay = cfg.layout or Layout()
    worlds = episode_worlds(cfg, 0, 0, SAMPLES)
    fig, ax = plt.subplots(figsize=(7.2, 7.2 * min(1.6, max(0.6, cfg.height_m / cfg.width_m))), dpi=110)
    ax.add_patch(Rectangle((0, 0), cfg.width_m, cfg.height_m, fill=False, lw=1.5, color="black"))
    pad = 0.04 * max(cfg.width_m, cfg.height_m)
    ax.set_xlim(-pad, cfg.width_m + pad)
    ax.set_ylim(-pad, cfg.height_m + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    handles = []

    # the PA: fixed disc, or the square its centre is drawn in
    if lay.pa_center_m is not None:
        handles.append(ax.add_patch(Circle(lay.pa_center_m, cfg.pa_radius_m, color=PA, alpha=0.8,
                                           label="PA (fixed)")))
        pa = np.asarray(lay.pa_center_m)
    else:
        side = cfg.pa_region_m
        handles.append(ax.add_patch(Rectangle((cfg.width_m / 2 - side / 2, cfg.height_m / 2 - side / 2), side, side,
                                              fill=True, color=PA, alpha=0.12, hatch="//", ls="--",
                                              label="PA centre drawn here")))
        ax.scatter(*worlds.pa_center_m.T, s=6, color=PA, alpha=0.5)
        pa = np.array([cfg.width_m / 2, cfg.height_m / 2])
    # NFZs: fixed solid with their index, drawn ones as faint outlines of the sampled episodes
    for i, c in enumerate(lay.nfz):
        patch = ax.add_patch(Circle(c.center_m, c.radius_m, color=NFZ, alpha=0.85,
                                    label="NFZ (fixed)" if i == 0 else None))
        if i == 0:
            handles.append(patch)
        ax.annotate(str(i), c.center_m, ha="center", va="center", color="white", fontsize=8, weight="bold")
    k0 = len(lay.nfz)
    if cfg.n_nfz > k0:
        for b in range(min(SAMPLES, NFZ_EPISODES)):
            for c, r, p in zip(worlds.nfz_center_m[b, k0:], worlds.nfz_radius_m[b, k0:], worlds.nfz_present[b, k0:]):
                if p:
                    ax.add_patch(Circle(c, r, fill=False, color=NFZ, alpha=0.25, lw=0.8))
        handles.append(ax.add_patch(Circle((0, 0), 0, fill=False, color=NFZ, alpha=0.5,
                                           label=f"{cfg.n_nfz - k0} NFZ(s) drawn ({NFZ_EPISODES} episodes)")))
    # pursuers: fixed triangles with heading arrows; the ring the others are drawn in
    r_lo = cfg.pa_radius_m + 5.0
    r_hi = max(cfg.pursuer_spawn_radius_m, r_lo)
    some_drawn = cfg.n_pursuers_max > len(lay.pursuers)
    if lay.pa_center_m is not None and some_drawn:
        handles.append(ax.add_patch(Wedge(pa, r_hi, 0, 360, width=r_hi - r_lo, color=PURSUER, alpha=0.10,
                                          label="drawn pursuer starts")))
    m = len(lay.pursuers)
    drawn = worlds.pos_m[:, m:-1][worlds.present[:, m:-1]]
    if some_drawn:
        ax.scatter(*drawn.T, s=5, color=PURSUER, alpha=0.35, label=None if lay.pa_center_m is not None
                   else "drawn pursuer starts")
    for i, s in enumerate(lay.pursuers):
        h = ax.scatter(*s.pos_m, marker="^", s=70, color=PURSUER, edgecolor="black", zorder=5,
                       label="pursuer start (fixed)" if i == 0 else None)
        if i == 0:
            handles.append(h)
        ax.annotate(f"P{i}", s.pos_m, textcoords="offset points", xytext=(6, 6), fontsize=8, color=PURSUER)
        if s.heading_deg is not None:
            d = 0.05 * max(cfg.width_m, cfg.height_m) * np.array([np.cos(np.radians(s.heading_deg)),
                                                                   np.sin(np.radians(s.heading_deg))])
            ax.annotate("", np.asarray(s.pos_m) + d, s.pos_m, arrowprops={"arrowstyle": "->", "color": PURSUER})
    # the enemy: fixed cross, a sector wedge, or the circle it is drawn outside of
    if lay.enemy_pos_m is not None:
        handles.append(ax.scatter(*lay.enemy_pos_m, marker="X", s=90, color=ENEMY, edgecolor="black", zorder=5,
                                  label="enemy start (fixed)"))
    elif lay.enemy_sector is not None:
        s = lay.enemy_sector
        handles.append(ax.add_patch(Wedge(pa, s.distance_m[1], s.bearing_deg[0], s.bearing_deg[1],
                                          width=s.distance_m[1] - s.distance_m[0], color=ENEMY, alpha=0.18,
                                          label="enemy start drawn in this sector")))
    else:
        handles.append(ax.add_patch(Circle(pa, cfg.evader_spawn_min_dist_m, fill=False, ls="--", color=ENEMY,
                                           alpha=0.6, label=f"enemy drawn beyond {cfg.evader_spawn_min_dist_m:g} m "
                                                            f"of the PA")))
    if lay.enemy_pos_m is None:
        ax.scatter(*worlds.pos_m[:, -1].T, s=8, color=ENEMY, alpha=0.5, marker="x")
    ax.set_title(title, fontsize=10)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.text(0.99, 0.01, f"dots: where {SAMPLES} sampled episodes (seed 0) put the drawn parts", ha="right",
             fontsize=7, color="#555555")
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)


def _xy(p) -> str:
    return f"({p[0]:.1f}, {p[1]:.1f}) m"


def _geo(lay: Layout, p) -> str:
    if lay.home_deg is None:
        return ""
    from sim import frames
    lat, lon = frames.enu_to_geodetic(np.asarray(p, float), *lay.home_deg)
    return f" (lat {float(lat):.7f}, lon {float(lon):.7f})"

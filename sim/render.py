"""A picture of one battlefield (matplotlib, Agg): the PA, NFZs, UAVs with headings and trails, the encirclement
circle and radar fans. Used by the PettingZoo env's `rgb_array` render and by `swarm demo`."""

from __future__ import annotations

import numpy as np

from sim.config import ScenarioConfig
from sim.world import Outcome, World

PURSUER_COLOUR = "#1f77b4"
EVADER_COLOUR = "#d62728"
PA_COLOUR = "#2ca02c"
NFZ_COLOUR = "#7f7f7f"


def draw(ax, world: World, cfg: ScenarioConfig, index: int = 0, trails: np.ndarray | None = None,
         title: str | None = None) -> None:
    """Draw world `index` on a matplotlib axis. `trails`: [T, A, 2] past positions of that world (optional)."""
    from matplotlib.patches import Circle, Wedge

    w = world.index(index)
    ax.set_xlim(0, cfg.width_m)
    ax.set_ylim(0, cfg.height_m)
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.add_patch(Circle(w.pa_center_m[0], w.pa_radius_m[0], color=PA_COLOUR, alpha=0.35, label="protected asset"))
    for c, r, p in zip(w.nfz_center_m[0], w.nfz_radius_m[0], w.nfz_present[0]):
        if p:
            ax.add_patch(Circle(c, r, color=NFZ_COLOUR, alpha=0.5))
    enemy = w.pos_m[0, -1]
    ax.add_patch(Circle(enemy, cfg.encircle_radius_m, fill=False, ls="--", color=EVADER_COLOUR, alpha=0.6))
    ax.add_patch(Circle(enemy, cfg.capture_radius_m, fill=False, ls=":", color=EVADER_COLOUR, alpha=0.4))
    if trails is not None and len(trails) > 1:
        for a in range(w.n_agents):
            if w.present[0, a]:
                colour = EVADER_COLOUR if a == w.evader else PURSUER_COLOUR
                ax.plot(trails[:, a, 0], trails[:, a, 1], color=colour, lw=0.8, alpha=0.6)
    for a in range(w.n_agents):
        if not w.present[0, a]:
            continue
        colour = EVADER_COLOUR if a == w.evader else PURSUER_COLOUR
        x, y = w.pos_m[0, a]
        h = w.heading_rad[0, a]
        if w.alive[0, a]:
            deg = np.degrees(h)
            half = np.degrees(cfg.radar_half_angle_rad)
            ax.add_patch(Wedge((x, y), cfg.radar_range_m, deg - half, deg + half, color=colour, alpha=0.05))
            ax.arrow(x, y, 12 * np.cos(h), 12 * np.sin(h), head_width=5, color=colour, length_includes_head=True)
            ax.plot([x], [y], "o", color=colour, ms=4)
        else:
            ax.plot([x], [y], "x", color=colour, ms=6)
    outcome = Outcome(int(w.outcome[0]))
    label = title or f"t = {w.step[0] * cfg.dt_s:.1f} s, {outcome.name.lower()}"
    ax.set_title(label)


def render_rgb(world: World, cfg: ScenarioConfig, index: int = 0, size_px: int = 480) -> np.ndarray:
    """[size, size, 3] uint8 picture of world `index`."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(size_px / 100, size_px / 100), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    draw(ax, world, cfg, index)
    fig.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def save_png(path, world: World, cfg: ScenarioConfig, trails: np.ndarray | None = None, index: int = 0,
             title: str | None = None) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 7), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    draw(ax, world, cfg, index, trails, title)
    fig.tight_layout()
    fig.savefig(path)

"""QGroundControl plan files (.plan, JSON) to and from a scenario's `[layout]`.

Format (QGroundControl developer guide, "Plan File Format"): top level `fileType` "Plan", `version` 1,
`groundStation`, `mission` (`version` 2, `plannedHomePosition` [lat, lon, alt AMSL], `items`), `geoFence`
(`version` 2, `circles`: [{`circle`: {`center`: [lat, lon], `radius`}, `inclusion`, `version` 1}], `polygons`:
[{`polygon`: [[lat, lon], ...], `inclusion`, `version` 1}]) and `rallyPoints` (`version` 2, `points`:
[[lat, lon, alt], ...]).

What maps to what:
- exclusion circles <-> the fixed NFZs;
- the inclusion polygons and circles <-> the battlefield: their bounding box (the world is an axis-aligned
  W x H rectangle, so an inclusion polygon becomes the rectangle around it); export writes the rectangle;
- rally points <-> the pursuers' starts (a plan has no headings: they are drawn);
- the PA: import takes it from --pa-lat/--pa-lon, a rally point (--pa-rally N) or the planned home (--pa-home);
  export writes it as the planned home. The PA radius and the enemy's start have no place in a plan.
Exclusion polygons are refused: the world's NFZs are circles.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sim import frames
from sim.config import ScenarioConfig
from sim.layout import layout_toml
from swarm.errors import UserError

RALLY_ALT_M = 30.0          # rally point altitude written on export (the world is flat; `swarm fly --alt` default)


@dataclass(frozen=True)
class PaChoice:
    """Where the imported PA comes from: a point, a rally point's index, the planned home, or nowhere (drawn)."""
    latlon_deg: tuple[float, float] | None = None
    rally_index: int | None = None
    home: bool = False
    radius_m: float | None = None


# -- import ----------------------------------------------------------------------------------------------------------
def read_plan(path: Path) -> dict:
    try:
        plan = json.loads(Path(path).read_text())
    except OSError as err:
        raise UserError(f"{path}: cannot read ({err.strerror})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise UserError(f"{path}: not a JSON plan file ({err})") from None
    if not isinstance(plan, dict) or plan.get("fileType") != "Plan":
        raise UserError(f"{path}: not a QGroundControl plan (fileType is not \"Plan\")")
    return plan


def plan_to_toml(plan: dict, pa: PaChoice, source: str, default_size_m: float = 500.0) -> str:
    """The scenario TOML of a plan (geodetic positions around the battlefield's south-west corner), checked by
    sim.config before it is returned: a plan the world cannot fly is refused here, naming the item."""
    fence = _get(plan, "geoFence", dict, {}, source)
    circles = _get(fence, "circles", list, [], f"{source} geoFence")
    polygons = _get(fence, "polygons", list, [], f"{source} geoFence")
    rally = [_latlon(p, f"{source} rallyPoints.points[{i}]")
             for i, p in enumerate(_get(_get(plan, "rallyPoints", dict, {}, source), "points", list, [],
                                        f"{source} rallyPoints"))]
    mission = _get(plan, "mission", dict, {}, source)
    planned_home = mission.get("plannedHomePosition")
    planned_home = _latlon(planned_home, f"{source} mission.plannedHomePosition") if planned_home else None

    nfz, inclusion = [], []          # (lat, lon, radius m) / [N, 2] lat-lon rings
    for i, c in enumerate(circles):
        where = f"{source} geoFence.circles[{i}]"
        body = _get(c, "circle", dict, None, where)
        centre, radius = _latlon(body.get("center"), f"{where}.circle.center"), body.get("radius")
        if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not radius > 0:
            raise UserError(f"{where}.circle.radius = {radius!r}: expected a radius in metres > 0")
        (inclusion if c.get("inclusion", True) else nfz).append((*centre, float(radius)))
    rings = []
    for i, p in enumerate(polygons):
        where = f"{source} geoFence.polygons[{i}]"
        if not p.get("inclusion", True):
            raise UserError(f"{where} is an exclusion polygon: the world's no-fly zones are circles; draw it as "
                            f"exclusion circles in QGroundControl (or leave it out)")
        ring = [_latlon(v, f"{where}.polygon[{j}]") for j, v in enumerate(_get(p, "polygon", list, None, where))]
        if len(ring) < 3:
            raise UserError(f"{where}: a polygon needs at least 3 vertices, got {len(ring)}")
        rings.append(ring)

    pa_latlon = _pa_point(pa, rally, planned_home, source)
    starts = [p for i, p in enumerate(rally) if i != pa.rally_index]

    # a provisional tangent plane to find the battlefield's rectangle, then the real one around its SW corner
    everything = [p for r in rings for p in r] + [c[:2] for c in inclusion + nfz] + rally
    ref = planned_home or pa_latlon or (everything[0] if everything else None)
    if ref is None:
        raise UserError(f"{source}: nothing to import (no fence, rally points or planned home, and no --pa-lat/--pa-lon)")
    lo, hi = _bounds(rings, inclusion, ref)
    if lo is None:               # no inclusion fence: a default square around the PA (else the planned home)
        centre = frames.geodetic_to_enu(*(pa_latlon or ref), *ref)
        lo, hi = centre - default_size_m / 2, centre + default_size_m / 2
    sw_lat, sw_lon = (float(v) for v in frames.enu_to_geodetic(lo, *ref))
    if rings or inclusion:       # again on the plane around the corner itself: the plane's scale depends on it
        lo, hi = _bounds(rings, inclusion, (sw_lat, sw_lon))
        sw_lat, sw_lon = (float(v) for v in frames.enu_to_geodetic(lo, sw_lat, sw_lon))
    width_m, height_m = (round(float(v), 3) for v in hi - lo)   # to the mm: the plane is no finer

    table: dict[str, Any] = {"home": [sw_lat, sw_lon]}
    notes = {}
    if pa_latlon is not None:
        table["pa"] = {"latlon_deg": list(pa_latlon)} | ({"radius_m": pa.radius_m} if pa.radius_m else {})
        notes["pa"] = _pa_note(pa)
    if nfz:
        table["nfz"] = [{"latlon_deg": [la, lo_], "radius_m": r} for la, lo_, r in nfz]
    if starts:
        table["pursuers"] = [{"latlon_deg": list(p)} for p in starts]
    head = [f"# Imported from {source} by `swarm scenario import`: exclusion circles are the NFZs, rally points the",
            "# pursuers' starts (headings drawn), the inclusion fence's bounding box the battlefield.",
            "# Positions are geodetic around `home`, the battlefield's south-west corner (the ENU origin).",
            f"width_m = {width_m!r}  # east-west extent of the fence (m)",
            f"height_m = {height_m!r}  # north-south extent of the fence (m)"]
    if pa_latlon is None:
        head.append("# no PA given (--pa-lat/--pa-lon, --pa-rally or --pa-home): it is drawn per episode")
    text = "\n".join(head) + "\n\n" + layout_toml(table, notes)
    import tomllib
    ScenarioConfig.from_dict(tomllib.loads(text), where=f"{source} as a scenario")
    return text


def _pa_point(pa: PaChoice, rally, planned_home, source) -> tuple[float, float] | None:
    if pa.latlon_deg is not None:
        return pa.latlon_deg
    if pa.rally_index is not None:
        if not 0 <= pa.rally_index < len(rally):
            raise UserError(f"--pa-rally {pa.rally_index}: {source} has {len(rally)} rally point(s) "
                            f"(0..{len(rally) - 1})")
        return rally[pa.rally_index]
    if pa.home:
        if planned_home is None:
            raise UserError(f"--pa-home: {source} has no mission.plannedHomePosition")
        return planned_home
    return None


def _pa_note(pa: PaChoice) -> str:
    if pa.rally_index is not None:
        return f"the PA: rally point {pa.rally_index} of the plan (--pa-rally)"
    return "the PA: the plan's planned home (--pa-home)" if pa.home else "the PA: --pa-lat/--pa-lon"


def _bounds(rings, inclusion, ref):
    pts = [frames.geodetic_to_enu(la, lo, *ref) for r in rings for la, lo in r]
    for la, lo, r in inclusion:
        c = frames.geodetic_to_enu(la, lo, *ref)
        pts += [c - r, c + r]
    if not pts:
        return None, None
    pts = np.array(pts)
    return pts.min(axis=0), pts.max(axis=0)


def _get(d: Any, key: str, kind: type, default: Any, where: str) -> Any:
    if not isinstance(d, dict):
        raise UserError(f"{where}: expected a JSON object")
    if key not in d:
        if default is None:
            raise UserError(f"{where}: {key} is missing")
        return default
    if not isinstance(d[key], kind):
        raise UserError(f"{where}.{key}: expected a JSON {'object' if kind is dict else 'list'}")
    return d[key]


def _latlon(v: Any, where: str) -> tuple[float, float]:
    ok = (isinstance(v, list) and len(v) >= 2
          and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v[:2]))
    if not ok or not (-90 <= v[0] <= 90 and -180 <= v[1] <= 180):
        raise UserError(f"{where} = {v!r}: expected [latitude, longitude(, altitude)] in degrees")
    return float(v[0]), float(v[1])


# -- export ------------------------------------------------------------------------------------------------------------
def scenario_to_plan(cfg: ScenarioConfig, default_home_deg: tuple[float, float]) -> tuple[dict, list[str]]:
    """(the plan, notes on what it leaves out). Positions go through sim.frames around the layout's home (else
    `default_home_deg`, the SITL's default origin)."""
    layout = cfg.layout
    home = layout.home_deg if layout is not None and layout.home_deg is not None else default_home_deg
    notes = [] if layout is not None and layout.home_deg is not None else [
        f"no layout.home: the battlefield's south-west corner is put at {home[0]}, {home[1]} (swarm sitl's default)"]

    def geo(xy) -> list[float]:
        lat, lon = frames.enu_to_geodetic(np.asarray(xy, float), *home)
        return [float(lat), float(lon)]

    corners = [(0.0, 0.0), (cfg.width_m, 0.0), (cfg.width_m, cfg.height_m), (0.0, cfg.height_m)]
    polygons = [{"inclusion": True, "polygon": [geo(c) for c in corners], "version": 1}]
    circles, rally = [], []
    pa_xy = (cfg.width_m / 2, cfg.height_m / 2)
    if layout is not None:
        circles = [{"circle": {"center": geo(c.center_m), "radius": c.radius_m}, "inclusion": False, "version": 1}
                   for c in layout.nfz]
        rally = [geo(s.pos_m) + [RALLY_ALT_M] for s in layout.pursuers]
        if layout.pa_center_m is not None:
            pa_xy = layout.pa_center_m
            notes.append(f"the PA is the planned home; its radius ({cfg.pa_radius_m:g} m) is not in the plan "
                         f"(import with --pa-home --pa-radius-m {cfg.pa_radius_m:g})")
        else:
            notes.append("the PA is drawn per episode: the planned home is the battlefield's centre")
        if any(s.heading_deg is not None for s in layout.pursuers):
            notes.append("pursuer headings are not in the plan (rally points have none)")
        if layout.enemy_pos_m is not None or layout.enemy_sector is not None:
            notes.append("the enemy's start is not in the plan (a plan has no place for it)")
        if cfg.n_nfz > len(layout.nfz):
            notes.append(f"{cfg.n_nfz - len(layout.nfz)} NFZ(s) drawn per episode are not in the plan")
    elif cfg.n_nfz:
        notes.append(f"no [layout]: the {cfg.n_nfz} NFZs and the PA are drawn per episode, not in the plan")
    plan = {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "mission": {"version": 2, "firmwareType": 3, "vehicleType": 2, "cruiseSpeed": 15, "hoverSpeed": 5,
                    "globalPlanAltitudeMode": 1, "items": [], "plannedHomePosition": geo(pa_xy) + [0.0]},
        "geoFence": {"version": 2, "circles": circles, "polygons": polygons},
        "rallyPoints": {"version": 2, "points": rally},
    }
    return plan, notes

"""Fixed layouts: the parts of a site a scenario file pins down (its `[layout]` table); the rest is drawn as usual.

Frame: ENU metres, x east, y north, origin at the battlefield's south-west corner; headings and bearings in degrees
counter-clockwise from east (the world's convention). A position is either `xy_m = [east, north]` or
`latlon_deg = [lat, lon]` (WGS-84), converted by `sim.frames` on a tangent plane around `home`, the geodetic point
of the ENU origin (the same point as `swarm sitl --home`).

    [layout]
    home = [-35.363261, 149.165230]                    # needed only by latlon_deg positions
    pa = {xy_m = [250, 250], radius_m = 30}            # radius_m left out: the scenario's pa_radius_m
    nfz = [{xy_m = [200, 320], radius_m = 25}]         # the first NFZ slots (n_nfz: see below)
    pursuers = [{xy_m = [250, 200], heading_deg = 90}] # pursuer i starts here; heading left out: drawn
    enemy = {xy_m = [480, 480]}                        # a point, or a sector around the PA centre:
    # enemy = {bearing_deg = [30, 60], distance_m = [300, 350]}

The listed NFZs fill the first of the n_nfz slots and n_nfz - len(nfz) more are drawn; a file that lists NFZs and
sets no n_nfz has exactly those. The layout's PA radius, when given, replaces pa_radius_m. Pursuer i (of the team
drawn for the episode) starts at pursuers[i]; pursuers past the list are drawn around the PA as usual.

Everything the layout leaves out is drawn from the episode's generator exactly as without a layout
(`sim.layout_sample`). `check` refuses, before anything runs, a layout that cannot be flown: an NFZ over the PA, a
start inside an NFZ or outside the battlefield, more starts than slots; each error names the item and its values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim import frames

Point = tuple[float, float]
_POSITION_KEYS = ("xy_m", "latlon_deg")


class LayoutError(ValueError):
    """A `[layout]` item is malformed or cannot be flown (sim.config re-raises it as ConfigError)."""


@dataclass(frozen=True)
class Circle:
    center_m: Point                 # ENU
    radius_m: float


@dataclass(frozen=True)
class Start:
    pos_m: Point                    # ENU
    heading_deg: float | None       # CCW from east; None: drawn


@dataclass(frozen=True)
class Sector:
    """Enemy starts drawn at a bearing in [lo, hi] (deg CCW from east) and a distance in [lo, hi] m from the PA."""
    bearing_deg: tuple[float, float]
    distance_m: tuple[float, float]


@dataclass(frozen=True)
class Layout:
    home_deg: Point | None = None          # (lat, lon) of the ENU origin
    pa_center_m: Point | None = None
    pa_radius_m: float | None = None        # None: the scenario's pa_radius_m
    nfz: tuple[Circle, ...] = ()
    pursuers: tuple[Start, ...] = ()
    enemy_pos_m: Point | None = None
    enemy_sector: Sector | None = None

    @property
    def empty(self) -> bool:
        return self == Layout(home_deg=self.home_deg)

    # -- reading ------------------------------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: Any, where: str = "layout") -> "Layout":
        table = _table(data, where, ("home", "pa", "nfz", "pursuers", "enemy"))
        home = None
        if "home" in table:
            lat, lon = _pair(table["home"], f"{where}.home")
            if not (-90 <= lat <= 90 and -180 <= lon <= 180):
                raise LayoutError(f"{where}.home = [{lat}, {lon}]: latitude must be in [-90, 90] and longitude in "
                                  f"[-180, 180] degrees")
            home = (lat, lon)
        pa_center = pa_radius = None
        if "pa" in table:
            pa = _table(table["pa"], f"{where}.pa", _POSITION_KEYS + ("radius_m",))
            pa_center = _position(pa, f"{where}.pa", home)
            pa_radius = _positive(pa["radius_m"], f"{where}.pa.radius_m") if "radius_m" in pa else None
        nfz = []
        for i, item in enumerate(_list(table.get("nfz", []), f"{where}.nfz")):
            name = f"{where}.nfz[{i}]"
            t = _table(item, name, _POSITION_KEYS + ("radius_m",))
            if "radius_m" not in t:
                raise LayoutError(f"{name}: radius_m is missing")
            nfz.append(Circle(_position(t, name, home), _positive(t["radius_m"], f"{name}.radius_m")))
        starts = []
        for i, item in enumerate(_list(table.get("pursuers", []), f"{where}.pursuers")):
            name = f"{where}.pursuers[{i}]"
            t = _table(item, name, _POSITION_KEYS + ("heading_deg",))
            heading = _number(t["heading_deg"], f"{name}.heading_deg") if "heading_deg" in t else None
            starts.append(Start(_position(t, name, home), heading))
        enemy_pos = sector = None
        if "enemy" in table:
            name = f"{where}.enemy"
            t = _table(table["enemy"], name, _POSITION_KEYS + ("bearing_deg", "distance_m"))
            if any(k in t for k in _POSITION_KEYS):
                if "bearing_deg" in t or "distance_m" in t:
                    raise LayoutError(f"{name}: give a point (xy_m or latlon_deg) or a sector (bearing_deg and "
                                      f"distance_m), not both")
                enemy_pos = _position(t, name, home)
            else:
                if not ("bearing_deg" in t and "distance_m" in t):
                    raise LayoutError(f"{name}: expected a point (xy_m or latlon_deg) or a sector (bearing_deg = "
                                      f"[lo, hi] and distance_m = [lo, hi])")
                b_lo, b_hi = _pair(t["bearing_deg"], f"{name}.bearing_deg")
                d_lo, d_hi = _pair(t["distance_m"], f"{name}.distance_m")
                if not (b_lo <= b_hi <= b_lo + 360):
                    raise LayoutError(f"{name}.bearing_deg = [{b_lo}, {b_hi}]: needs lo <= hi <= lo + 360 "
                                      f"(counter-clockwise from lo to hi)")
                if not (0 <= d_lo <= d_hi):
                    raise LayoutError(f"{name}.distance_m = [{d_lo}, {d_hi}]: needs 0 <= lo <= hi")
                sector = Sector((b_lo, b_hi), (d_lo, d_hi))
        return cls(home, pa_center, pa_radius, tuple(nfz), tuple(starts), enemy_pos, sector)

    def to_dict(self) -> dict:
        """The layout as a `[layout]` table in ENU metres (what `from_dict` reads back to an equal layout)."""
        out: dict[str, Any] = {}
        if self.home_deg is not None:
            out["home"] = list(self.home_deg)
        if self.pa_center_m is not None:
            out["pa"] = {"xy_m": list(self.pa_center_m)}
            if self.pa_radius_m is not None:
                out["pa"]["radius_m"] = self.pa_radius_m
        if self.nfz:
            out["nfz"] = [{"xy_m": list(c.center_m), "radius_m": c.radius_m} for c in self.nfz]
        if self.pursuers:
            out["pursuers"] = [{"xy_m": list(s.pos_m)} | ({} if s.heading_deg is None else
                                                          {"heading_deg": s.heading_deg}) for s in self.pursuers]
        if self.enemy_pos_m is not None:
            out["enemy"] = {"xy_m": list(self.enemy_pos_m)}
        elif self.enemy_sector is not None:
            out["enemy"] = {"bearing_deg": list(self.enemy_sector.bearing_deg),
                            "distance_m": list(self.enemy_sector.distance_m)}
        return out

    # -- checking against the scenario ----------------------------------------------------------------------------
    def check(self, cfg) -> None:
        """LayoutError naming the first item that cannot be flown in `cfg` (a ScenarioConfig)."""
        W, H = cfg.width_m, cfg.height_m
        pa_r = cfg.pa_radius_m if self.pa_radius_m is None else self.pa_radius_m

        def inside(p: Point) -> bool:
            return 0.0 <= p[0] <= W and 0.0 <= p[1] <= H

        if self.pa_center_m is not None and not inside(self.pa_center_m):
            raise LayoutError(f"layout.pa at {_xy(self.pa_center_m)} is outside the {W:g} x {H:g} m battlefield")
        if len(self.nfz) > cfg.n_nfz:
            raise LayoutError(f"layout.nfz lists {len(self.nfz)} NFZs but n_nfz = {cfg.n_nfz} (the NFZ slots; "
                              f"n_nfz counts the fixed ones and the drawn ones)")
        for i, c in enumerate(self.nfz):
            if not inside(c.center_m):
                raise LayoutError(f"layout.nfz[{i}] at {_xy(c.center_m)} (radius {c.radius_m:g} m) is outside the "
                                  f"{W:g} x {H:g} m battlefield")
            if self.pa_center_m is not None and _dist(c.center_m, self.pa_center_m) < c.radius_m + pa_r:
                raise LayoutError(f"layout.nfz[{i}] at {_xy(c.center_m)} (radius {c.radius_m:g} m) overlaps the PA "
                                  f"at {_xy(self.pa_center_m)} (radius {pa_r:g} m)")
        if len(self.pursuers) > cfg.n_pursuer_slots:   # the slots: a team cut smaller flies the first starts
            slots = "n_pursuers_max" if cfg.pursuer_slots is None else "pursuer_slots"
            raise LayoutError(f"layout.pursuers lists {len(self.pursuers)} starts but {slots} = "
                              f"{cfg.n_pursuer_slots}")
        points = [(f"layout.pursuers[{i}]", s.pos_m) for i, s in enumerate(self.pursuers)]
        if self.enemy_pos_m is not None:
            points.append(("layout.enemy", self.enemy_pos_m))
        for name, p in points:
            if not inside(p):
                raise LayoutError(f"{name} at {_xy(p)} is outside the {W:g} x {H:g} m battlefield")
            for i, c in enumerate(self.nfz):
                if _dist(p, c.center_m) < c.radius_m + cfg.danger_dist_m:   # closer is a collision at once
                    raise LayoutError(f"{name} at {_xy(p)} is inside layout.nfz[{i}] at {_xy(c.center_m)} "
                                      f"(radius {c.radius_m:g} m, plus danger_dist_m {cfg.danger_dist_m:g})")
        for a in range(len(points)):
            for b in range(a + 1, len(points)):
                if _dist(points[a][1], points[b][1]) <= cfg.danger_dist_m:
                    raise LayoutError(f"{points[a][0]} at {_xy(points[a][1])} and {points[b][0]} at "
                                      f"{_xy(points[b][1])} are within danger_dist_m = {cfg.danger_dist_m:g} m")
        if self.enemy_pos_m is not None and self.pa_center_m is not None:
            if _dist(self.enemy_pos_m, self.pa_center_m) <= pa_r:
                raise LayoutError(f"layout.enemy at {_xy(self.enemy_pos_m)} is inside the PA (a breach at once)")
        if self.enemy_sector is not None:
            self._check_sector(cfg, pa_r)

    def _check_sector(self, cfg, pa_r: float) -> None:
        s = self.enemy_sector
        where = f"layout.enemy sector (bearing_deg {list(s.bearing_deg)}, distance_m {list(s.distance_m)})"
        if s.distance_m[0] <= pa_r:
            raise LayoutError(f"{where} starts inside the PA (radius {pa_r:g} m): distance_m must start beyond it")
        if self.pa_center_m is None:
            return  # the sector moves with a drawn PA; sim.layout_sample falls back when none of it fits
        if not sector_grid_ok(self, cfg).any():
            raise LayoutError(f"{where} around the PA at {_xy(self.pa_center_m)} lies wholly outside the "
                              f"battlefield or inside NFZs")


def sector_points(sector: Sector, center_m, u: np.ndarray) -> np.ndarray:
    """[..., 2] ENU points of the sector around `center_m` [..., 2] from uniforms u [..., 2] in [0, 1)
    (bearing, then distance; uniform in each, not in area)."""
    b = np.radians(sector.bearing_deg[0] + u[..., 0] * (sector.bearing_deg[1] - sector.bearing_deg[0]))
    d = sector.distance_m[0] + u[..., 1] * (sector.distance_m[1] - sector.distance_m[0])
    return np.asarray(center_m)[..., None, :] + d[..., None] * np.stack([np.cos(b), np.sin(b)], axis=-1)


def sector_grid_ok(layout: Layout, cfg) -> np.ndarray:
    """[N] which points of a 33 x 9 grid over the enemy's sector (around the fixed PA) are usable starts."""
    g = np.stack(np.meshgrid(np.linspace(0, 1, 33), np.linspace(0, 1, 9)), axis=-1).reshape(-1, 2)
    pts = sector_points(layout.enemy_sector, np.asarray(layout.pa_center_m)[None], g[None])[0]
    return usable_starts(pts, layout, cfg, margin_m=0.0)


def usable_starts(pts: np.ndarray, layout: Layout, cfg, margin_m: float) -> np.ndarray:
    """[...] True where the ENU points [..., 2] lie `margin_m` inside the battlefield and clear of the fixed NFZs
    by spawn_clearance_m."""
    ok = ((pts[..., 0] >= margin_m) & (pts[..., 0] <= cfg.width_m - margin_m)
          & (pts[..., 1] >= margin_m) & (pts[..., 1] <= cfg.height_m - margin_m))
    for c in layout.nfz:
        ok &= np.hypot(pts[..., 0] - c.center_m[0], pts[..., 1] - c.center_m[1]) >= c.radius_m + cfg.spawn_clearance_m
    return ok


# -- parsing helpers -------------------------------------------------------------------------------------------------
def _table(value: Any, where: str, known: tuple[str, ...]) -> dict:
    if not isinstance(value, dict):
        raise LayoutError(f"{where}: expected a table, got {value!r}")
    unknown = sorted(set(value) - set(known))
    if unknown:
        raise LayoutError(f"{where}: unknown key(s) {', '.join(unknown)}; known keys: {', '.join(known)}")
    return value


def _list(value: Any, where: str) -> list:
    if not isinstance(value, list):
        raise LayoutError(f"{where}: expected a list of tables ([[{where}]] in TOML), got {value!r}")
    return value


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise LayoutError(f"{where} = {value!r}: expected a finite number")
    return float(value)


def _positive(value: Any, where: str) -> float:
    v = _number(value, where)
    if v <= 0:
        raise LayoutError(f"{where} = {value!r}: must be > 0")
    return v


def _pair(value: Any, where: str) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise LayoutError(f"{where} = {value!r}: expected two numbers [a, b]")
    return _number(value[0], where), _number(value[1], where)


def _position(t: dict, where: str, home: Point | None) -> Point:
    given = [k for k in _POSITION_KEYS if k in t]
    if len(given) != 1:
        raise LayoutError(f"{where}: give exactly one of xy_m = [east, north] (ENU m) or latlon_deg = [lat, lon]")
    if given[0] == "xy_m":
        return _pair(t["xy_m"], f"{where}.xy_m")
    lat, lon = _pair(t["latlon_deg"], f"{where}.latlon_deg")
    if home is None:
        raise LayoutError(f"{where}.latlon_deg = [{lat}, {lon}]: a geodetic position needs layout.home = [lat, lon] "
                          f"(the battlefield's south-west corner)")
    east, north = frames.geodetic_to_enu(lat, lon, *home)
    return float(east), float(north)


def _dist(a: Point, b: Point) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def _xy(p: Point) -> str:
    return f"({p[0]:.1f}, {p[1]:.1f}) m"


def layout_toml(table: dict, notes: dict[str, str] | None = None) -> str:
    """A `[layout]` table (the `to_dict` form, or the same with latlon_deg) as TOML; `notes` puts a comment line
    above an item, keyed like 'nfz[2]' or 'pa'."""
    notes = notes or {}
    lines = ["[layout]"]
    if "home" in table:
        lines.append(f"home = {_toml_value(table['home'])}  # lat, lon deg of the battlefield's south-west corner "
                     f"(the ENU origin)")
    for key in ("pa", "enemy"):
        if key in table:
            lines += _note(notes.get(key)) + [f"[layout.{key}]"] + [f"{k} = {_toml_value(v)}"
                                                                  for k, v in table[key].items()]
    for key in ("nfz", "pursuers"):
        for i, item in enumerate(table.get(key, [])):
            lines += _note(notes.get(f"{key}[{i}]")) + [f"[[layout.{key}]]  # {key}[{i}]"]
            lines += [f"{k} = {_toml_value(v)}" for k, v in item.items()]
    return "\n".join(lines) + "\n"


def _note(text: str | None) -> list[str]:
    return [f"# {text}"] if text else []


def _toml_value(v: Any) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(float(v)) if isinstance(v, float) else repr(v)

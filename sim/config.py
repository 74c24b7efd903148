"""Scenario configuration: every number the world and the task use, validated on load.

A scenario is a TOML file whose keys are the fields of `ScenarioConfig` (flat, SI units). Unknown
keys, wrong types and out-of-range values raise `ConfigError` naming the field, the value and what
is allowed. Values the paper (Table 1, sec. 2 and 4) does not give are the project's choices and
are marked `project choice` in their field docstring.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sim.layout import Layout, LayoutError, layout_toml

PAPER = "paper"
CHOICE = "project choice"


class ConfigError(ValueError):
    """A scenario value is missing, unknown, of the wrong type or out of range."""


def _f(default: float, lo: float, hi: float, source: str, doc: str) -> Any:
    return field(default=default, metadata={"lo": lo, "hi": hi, "source": source, "doc": doc})


@dataclass(frozen=True)
class ScenarioConfig:
    """The battlefield, the UAVs' limits, sensing, events and reward weights (SI units, ENU world)."""

    # -- battlefield ----------------------------------------------------------------------------
    width_m: float = _f(500.0, 50.0, 1e5, PAPER, "battlefield width W (x, east)")
    height_m: float = _f(500.0, 50.0, 1e5, PAPER, "battlefield height H (y, north)")
    dt_s: float = _f(0.5, 0.01, 5.0, CHOICE, "simulation time step")
    time_limit_s: float = _f(300.0, 1.0, 1e5, CHOICE, "episode time limit; reaching it counts as not captured")
    n_pursuers_min: int = _f(3, 1, 16, PAPER, "fewest pursuers per episode (paper: rand(3,6)); "
                             "n_pursuers_min = n_pursuers_max is a fixed team size")
    n_pursuers_max: int = _f(6, 1, 16, PAPER, "most pursuers per episode; also the slot count of the world arrays "
                             "unless pursuer_slots says more")
    n_nfz: int = _f(6, 0, 32, PAPER, "number of circular no-fly zones (6 in training; 0 and 10 in generalisation runs)")
    nfz_radius_min_m: float = _f(15.0, 1.0, 1e4, CHOICE, "smallest NFZ radius")
    nfz_radius_max_m: float = _f(40.0, 1.0, 1e4, CHOICE, "largest NFZ radius")
    pa_radius_m: float = _f(30.0, 1.0, 1e4, CHOICE, "protected-asset radius; the enemy inside it is a breach")
    pa_region_m: float = _f(200.0, 0.0, 1e5, CHOICE, "PA centre is drawn in a square of this side at the battlefield centre")
    pursuer_spawn_radius_m: float = _f(100.0, 1.0, 1e5, CHOICE, "pursuers start within this distance of the PA centre")
    evader_spawn_min_dist_m: float = _f(300.0, 0.0, 1e5, CHOICE, "the enemy starts at least this far from the PA centre")
    spawn_clearance_m: float = _f(10.0, 0.0, 1e4, CHOICE, "NFZ edges keep this far from spawn points and the PA edge")

    # -- kinematics (eq. 2) ---------------------------------------------------------------------
    pursuer_speed_min_m_s: float = _f(1.0, 0.0, 1e3, PAPER, "pursuer minimum speed")
    pursuer_speed_max_m_s: float = _f(2.5, 0.01, 1e3, PAPER, "pursuer maximum speed")
    evader_speed_min_m_s: float = _f(2.0, 0.0, 1e3, PAPER, "enemy minimum speed")
    speed_ratio: float = _f(1.4, 0.1, 20.0, PAPER,
                            "enemy max speed / pursuer max speed (paper: 3.5/2.5 = 1.4; Fig. 20 varies it up to 4)")
    accel_max_m_s2: float = _f(1.0, 0.01, 1e3, PAPER, "linear acceleration limit |a_v|")
    heading_rate_max_rad_s: float = _f(math.pi / 6, 0.01, 10.0, PAPER, "heading-rate limit |a_alpha|")

    # -- sensing ------------------------------------------------------------------------------------
    radar_range_m: float = _f(100.0, 1.0, 1e5, CHOICE, "radar range d_probe")
    radar_half_angle_rad: float = _f(math.pi / 3, 0.01, math.pi, CHOICE, "radar fan half-angle theta_probe (120 deg fan)")
    radar_max_tracks: int = _f(5, 1, 5, PAPER, "objects the radar tracks (the observation has 5 slots)")
    comm_range_m: float = _f(150.0, 0.0, 1e5, CHOICE, "comms range d_comm")
    comm_max_neighbours: int = _f(5, 0, 15, PAPER, "teammates a pursuer hears at most")

    # -- events ---------------------------------------------------------------------------------
    capture_radius_m: float = _f(10.0, 0.1, 1e4, CHOICE, "a pursuer this close to the enemy captures it")
    danger_dist_m: float = _f(2.0, 0.0, 1e4, CHOICE, "d_danger: two UAVs (or a UAV and an NFZ edge) this close collide")
    safe_dist_m: float = _f(8.0, 0.0, 1e4, CHOICE, "d_safe: inside it the danger reward starts")
    encircle_radius_m: float = _f(8.0, 0.1, 1e4, CHOICE,
                                  "d_expect_i_tar: radius of the encirclement circle around the enemy (inside capture radius, so reaching a slot captures)")

    # -- pursuer reward weights (eq. 24-28) -------------------------------------------------------------
    c_single: float = _f(1.0, -1e6, 1e6, CHOICE, "c1, weight of r_single")
    c_all: float = _f(1.0, -1e6, 1e6, CHOICE, "c2, weight of r_all")
    c_danger: float = _f(1.0, -1e6, 1e6, CHOICE, "c3, weight of r_danger")
    c_bound: float = _f(1.0, -1e6, 1e6, CHOICE, "c4, weight of r_bound")
    b_neighbour_per_m: float = _f(-0.002, -1e6, 1e6, CHOICE, "beta1: per metre of |d_ij - d_expect_ij| (mean over comms neighbours)")
    b_target_per_m: float = _f(-0.002, -1e6, 1e6, CHOICE, "beta2: per metre of |d_i_tar - d_expect_i_tar|")
    b_all_per_m: float = _f(0.2, -1e6, 1e6, CHOICE, "beta_all: per metre of progress toward the enemy (pursuer) or the PA (enemy)")
    b_danger_per_m: float = _f(-1.0, -1e6, 1e6, CHOICE, "beta_danger: per metre inside d_safe")
    collision_reward: float = _f(-30.0, -1e6, 1e6, PAPER, "r_danger at or inside d_danger")
    bound_reward: float = _f(-100.0, -1e6, 1e6, PAPER, "r_bound when outside [0,W]x[0,H]")
    capture_reward: float = _f(50.0, -1e6, 1e6, CHOICE,
                               "not in the paper: terminal reward to every pursuer on capture (and its negative to the enemy); 0 gives the paper's sum")
    breach_reward: float = _f(50.0, -1e6, 1e6, CHOICE,
                              "not in the paper: terminal reward to the enemy on breach (and its negative to every pursuer); 0 gives the paper's sum")

    # -- enemy reward weights (eq. 29-30) --------------------------------------------------------------
    evader_b_all: float = _f(1.0, -1e6, 1e6, CHOICE, "b1, weight of r'_all")
    evader_b_danger: float = _f(1.0, -1e6, 1e6, CHOICE, "b2, weight of r'_danger")
    evader_b_bound: float = _f(1.0, -1e6, 1e6, CHOICE, "b3, weight of r'_bound")
    evader_lost_reward: float = _f(0.0, -1e6, 1e6, CHOICE,
                                   "not in the paper: terminal reward to the enemy when it is lost (NFZ, bounds, "
                                   "collision); < 0 keeps a step cost from making a crash its best way out")
    evader_step_cost: float = _f(0.0, -1e6, 1e6, CHOICE,
                                 "not in the paper: subtracted from the enemy's reward every step it flies (0: the "
                                 "paper's reward); > 0 makes hiding until the time limit cost the enemy, so a "
                                 "co-trained enemy has a reason to attack")

    # -- world array slots: None is n_pursuers_max; more keeps a wider scenario's arrays (and random stream) ----
    pursuer_slots: int | None = field(default=None, metadata={"slots": True, "source": CHOICE, "doc": (
        "pursuer slots of the world arrays, at least n_pursuers_max (None: n_pursuers_max); set by "
        "with_team_size so that a fixed team flies in the arrays of the scenario it was cut from")})

    # -- fixed layout (sim.layout): the `[layout]` table; None draws the whole site as above -------------------------
    layout: Layout | None = field(default=None, metadata={"layout": True, "source": CHOICE,
                                                          "doc": "fixed PA, NFZs and starts (sim.layout)"})

    def __post_init__(self) -> None:
        if self.layout is not None and not isinstance(self.layout, Layout):
            raise ConfigError(f"layout = {self.layout!r}: expected a sim.layout.Layout (or a [layout] table in TOML)")
        if self.layout is not None and self.layout.pa_radius_m is not None:   # the layout's PA radius wins
            object.__setattr__(self, "pa_radius_m", self.layout.pa_radius_m)
        for f in _number_fields():
            value = getattr(self, f.name)
            want_int = f.type in ("int", int)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{f.name} = {value!r}: expected a number")
            if want_int and int(value) != value:
                raise ConfigError(f"{f.name} = {value!r}: expected a whole number")
            if not math.isfinite(value):
                raise ConfigError(f"{f.name} = {value!r}: must be finite")
            lo, hi = f.metadata["lo"], f.metadata["hi"]
            if not lo <= value <= hi:
                raise ConfigError(f"{f.name} = {value!r}: allowed range is [{lo}, {hi}] ({f.metadata['doc']})")
            object.__setattr__(self, f.name, int(value) if want_int else float(value))
        self._check_slots()
        self._check_relations()

    def _check_slots(self) -> None:
        slots = self.pursuer_slots
        if slots is None:
            return
        if isinstance(slots, bool) or not isinstance(slots, (int, float)) or int(slots) != slots:
            raise ConfigError(f"pursuer_slots = {slots!r}: expected a whole number")
        hi = _field("n_pursuers_max").metadata["hi"]
        if not 1 <= slots <= hi:
            raise ConfigError(f"pursuer_slots = {slots!r}: allowed range is [1, {hi}] ({_SLOTS_DOC})")
        object.__setattr__(self, "pursuer_slots", int(slots))

    def _check_relations(self) -> None:
        pairs = [
            ("n_pursuers_min", "n_pursuers_max"),
            ("nfz_radius_min_m", "nfz_radius_max_m"),
            ("pursuer_speed_min_m_s", "pursuer_speed_max_m_s"),
            ("evader_speed_min_m_s", "evader_speed_max_m_s"),
            ("danger_dist_m", "safe_dist_m"),
        ]
        for lo_name, hi_name in pairs:
            lo, hi = getattr(self, lo_name), getattr(self, hi_name)
            if lo > hi:
                raise ConfigError(f"{lo_name} = {lo} must not exceed {hi_name} = {hi}")
        if self.pursuer_slots is not None:
            if self.pursuer_slots < self.n_pursuers_max:
                raise ConfigError(f"pursuer_slots = {self.pursuer_slots} must be at least n_pursuers_max = "
                                  f"{self.n_pursuers_max}")
            if self.pursuer_slots == self.n_pursuers_max:   # one spelling of each config: None
                object.__setattr__(self, "pursuer_slots", None)
        if self.layout is not None:
            try:
                self.layout.check(self)
            except LayoutError as err:
                raise ConfigError(str(err)) from None
        if self.pa_region_m > min(self.width_m, self.height_m):
            raise ConfigError(f"pa_region_m = {self.pa_region_m} must fit in the battlefield "
                              f"({self.width_m} x {self.height_m} m)")
        diag = math.hypot(self.width_m, self.height_m)
        if self.evader_spawn_min_dist_m >= diag:
            raise ConfigError(f"evader_spawn_min_dist_m = {self.evader_spawn_min_dist_m} leaves no spawn point "
                              f"in a {self.width_m} x {self.height_m} m battlefield")

    # -- derived values -------------------------------------------------------------------------
    @property
    def n_pursuer_slots(self) -> int:
        """U, the pursuer slots of the world arrays (agent axis A = U + 1): pursuer_slots, else n_pursuers_max."""
        return self.n_pursuers_max if self.pursuer_slots is None else self.pursuer_slots

    @property
    def fixed_team_size(self) -> int | None:
        """The team size when every episode has the same one (n_pursuers_min = n_pursuers_max), else None."""
        return self.n_pursuers_max if self.n_pursuers_min == self.n_pursuers_max else None

    def with_team_size(self, n: int) -> "ScenarioConfig":
        """A fixed team of `n` pursuers: n_pursuers_min = n_pursuers_max = n, in this config's world arrays
        (pursuer_slots stays n_pursuer_slots, raised to `n` if `n` is more), so every episode draws what it drew
        here with n pursuers present (the team-size draw of a one-value range takes nothing from the stream)."""
        try:
            return self.replace(n_pursuers_min=n, n_pursuers_max=n, pursuer_slots=max(self.n_pursuer_slots, n))
        except ConfigError as err:
            raise ConfigError(f"team size {n}: {err}") from None

    @property
    def evader_speed_max_m_s(self) -> float:
        """Enemy maximum speed: speed_ratio times the pursuers' maximum (m/s)."""
        return self.speed_ratio * self.pursuer_speed_max_m_s

    @property
    def max_steps(self) -> int:
        """Steps until the time limit."""
        return int(math.ceil(self.time_limit_s / self.dt_s - 1e-9))

    @property
    def diagonal_m(self) -> float:
        return math.hypot(self.width_m, self.height_m)

    def replace(self, **changes: Any) -> "ScenarioConfig":
        """A copy with some fields changed (validated again)."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ConfigError(f"unknown scenario key(s): {', '.join(sorted(unknown))}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The numbers, and `layout` (its `[layout]` table) only when there is one: without a layout the dict is
        what it was before layouts existed (run logs and checkpoints compare it)."""
        out: dict[str, Any] = {f.name: getattr(self, f.name) for f in _number_fields()}
        if self.pursuer_slots is not None:   # only where it is not n_pursuers_max, as `layout`
            out["pursuer_slots"] = self.pursuer_slots
        if self.layout is not None:
            out["layout"] = self.layout.to_dict()
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "scenario") -> "ScenarioConfig":
        if not isinstance(data, dict):
            raise ConfigError(f"{where}: expected a table of keys, got {type(data).__name__}")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            hint = ", ".join(unknown)
            raise ConfigError(f"{where}: unknown key(s) {hint}; known keys: {', '.join(sorted(known))} "
                              f"(and the [layout] table)")
        data = dict(data)
        try:
            for name in ("layout", "pursuer_slots"):   # dataclasses.asdict of a config without one
                if name in data and data[name] is None:
                    del data[name]
            if "layout" in data:
                layout = Layout.from_dict(data.pop("layout"))
                if layout.nfz and "n_nfz" not in data:   # the listed NFZs are the site's, unless n_nfz asks for more
                    data["n_nfz"] = len(layout.nfz)
                data["layout"] = layout
            return cls(**data)
        except LayoutError as err:
            raise ConfigError(f"{where}: {err}") from None
        except ConfigError as err:
            raise ConfigError(f"{where}: {err}") from None

    @classmethod
    def load(cls, path: str | Path) -> "ScenarioConfig":
        """Read a TOML scenario; errors name the file, the field, the value and the allowed range."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as err:
            raise ConfigError(f"{path}: cannot read ({err.strerror})") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as err:
            raise ConfigError(f"{path}: not valid TOML ({err})") from None
        data = data.get("scenario", data) if set(data) <= {"scenario"} else data
        return cls.from_dict(data, where=str(path))

    def to_toml(self) -> str:
        """The config as TOML, each value with its source and meaning as a comment."""
        lines = ["# swarm scenario (SI units, ENU world)"]
        for f in _number_fields():
            value = getattr(self, f.name)
            note = f.metadata["doc"] if f.metadata["source"] == PAPER else f"{CHOICE}: {f.metadata['doc']}"
            lines.append(f"{f.name} = {value!r}  # {note}")
        if self.pursuer_slots is not None:
            lines.append(f"pursuer_slots = {self.pursuer_slots!r}  # {CHOICE}: {_SLOTS_DOC}")
        text = "\n".join(lines) + "\n"
        return text if self.layout is None else text + "\n" + layout_toml(self.layout.to_dict())


def field_docs() -> list[tuple[str, Any, str, str]]:
    """(name, default, source, meaning) for each scenario field, for documentation and --help."""
    return [(f.name, f.default, f.metadata["source"], f.metadata["doc"]) for f in _number_fields()]


@functools.cache
def _number_fields() -> tuple[dataclasses.Field, ...]:
    """The numeric fields (every field but `pursuer_slots` and `layout`, which may be None)."""
    return tuple(f for f in dataclasses.fields(ScenarioConfig)
                 if not f.metadata.get("layout") and not f.metadata.get("slots"))


def _field(name: str) -> dataclasses.Field:
    return next(f for f in dataclasses.fields(ScenarioConfig) if f.name == name)


_SLOTS_DOC = "pursuer slots of the world arrays, at least n_pursuers_max"

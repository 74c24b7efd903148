"""The world state: a struct of arrays with a leading batch axis.

Frame: ENU. x east in [0, W], y north in [0, H], metres; heading counter-clockwise from +x (east), radians,
wrapped to [-pi, pi). Agent axis A = cfg.n_pursuer_slots + 1: slots 0..U-1 are pursuers, slot U (the last) is
the enemy. A pursuer slot not used in this episode has `present = False`; a lost UAV has `alive = False`.
"""

from __future__ import annotations

import dataclasses
import enum
import operator
from dataclasses import dataclass

import numpy as np

from sim.config import ScenarioConfig
from sim.derived import derived
from sim.slots import assigned_slots


class Outcome(enum.IntEnum):
    """How an episode stands. Anything but RUNNING ends it."""

    RUNNING = 0
    CAPTURED = 1     # a pursuer came within capture_radius_m of the enemy: success
    BREACHED = 2     # the enemy entered the PA: failure
    TIMEOUT = 3      # time limit reached: not captured, but the PA was defended
    EVADER_LOST = 4  # the enemy collided with an NFZ or left the battlefield: not captured, defended


@dataclass(frozen=True, slots=True)
class World:
    """B worlds. Arrays are owned by the world; `step` returns a new World rather than writing into one."""

    pos_m: np.ndarray          # [B, A, 2] float64, ENU position
    speed_m_s: np.ndarray      # [B, A] float64, ground speed along heading
    heading_rad: np.ndarray    # [B, A] float64, ENU heading, CCW from east, in [-pi, pi)
    alive: np.ndarray          # [B, A] bool, flying (present and not lost)
    present: np.ndarray        # [B, A] bool, slot used in this episode
    slot: np.ndarray           # [B, A] int64, encirclement slot of each pursuer (0..n_slots-1), -1 if none
    n_slots: np.ndarray        # [B] int64, slots on the circle (= alive pursuers when last assigned)
    pa_center_m: np.ndarray    # [B, 2] float64
    pa_radius_m: np.ndarray    # [B] float64
    nfz_center_m: np.ndarray   # [B, K, 2] float64
    nfz_radius_m: np.ndarray   # [B, K] float64
    nfz_present: np.ndarray    # [B, K] bool
    step: np.ndarray           # [B] int64, steps taken this episode
    outcome: np.ndarray        # [B] int8, an Outcome

    @property
    def batch_size(self) -> int:
        return self.pos_m.shape[0]

    @property
    def n_agents(self) -> int:
        return self.pos_m.shape[1]

    @property
    def n_pursuer_slots(self) -> int:
        return self.pos_m.shape[1] - 1

    @property
    def evader(self) -> int:
        """Index of the enemy on the agent axis."""
        return self.pos_m.shape[1] - 1

    @property
    def pursuer_alive(self) -> np.ndarray:
        return self.alive[:, :-1]

    @property
    def n_pursuers(self) -> np.ndarray:
        """[B] pursuers present this episode."""
        return self.present[:, :-1].sum(axis=1)

    @property
    def done(self) -> np.ndarray:
        return self.outcome != Outcome.RUNNING

    def replace(self, **changes: np.ndarray) -> "World":
        unknown = changes.keys() - _FIELD_SET
        if unknown:
            raise TypeError(f"World has no field(s) {sorted(unknown)}")
        new = object.__new__(World)  # the fields set directly (a frozen dataclass's __init__ is a Python loop)
        for name, value in zip(_FIELDS, _field_values(self)):
            object.__setattr__(new, name, value)
        for name, value in changes.items():
            object.__setattr__(new, name, value)
        return new

    def index(self, rows: np.ndarray | slice | int) -> "World":
        """The worlds at `rows` (kept batched: an int gives B = 1)."""
        if isinstance(rows, (int, np.integer)):
            rows = slice(int(rows), int(rows) + 1)
        return World(**{f.name: getattr(self, f.name)[rows] for f in dataclasses.fields(self)})

    def copy(self) -> "World":
        return World(**{f.name: getattr(self, f.name).copy() for f in dataclasses.fields(self)})

    def read_only(self) -> "World":
        """Views of the arrays that raise on write: what policies are handed."""
        views = {}
        for f in dataclasses.fields(self):
            view = getattr(self, f.name).view()
            view.flags.writeable = False
            views[f.name] = view
        return World(**views)

    @staticmethod
    def concat(worlds: list["World"]) -> "World":
        return World(**{f.name: np.concatenate([getattr(w, f.name) for w in worlds])
                        for f in dataclasses.fields(World)})


_FIELDS = tuple(f.name for f in dataclasses.fields(World))
_FIELD_SET = frozenset(_FIELDS)
_field_values = operator.attrgetter(*_FIELDS)


def speed_limits(cfg: ScenarioConfig, n_agents: int) -> tuple[np.ndarray, np.ndarray]:
    """([A] minimum, [A] maximum) speed in m/s: pursuers first, the enemy last (read-only, in sim.derived)."""
    cache = derived(cfg).speed_limits
    if n_agents not in cache:
        cache[n_agents] = _speed_limits(cfg, n_agents)
    return cache[n_agents]


def _speed_limits(cfg: ScenarioConfig, n_agents: int) -> tuple[np.ndarray, np.ndarray]:
    lo = np.full(n_agents, cfg.pursuer_speed_min_m_s)
    hi = np.full(n_agents, cfg.pursuer_speed_max_m_s)
    lo[-1], hi[-1] = cfg.evader_speed_min_m_s, cfg.evader_speed_max_m_s
    lo.flags.writeable = hi.flags.writeable = False
    return lo, hi


def agent_names(n_pursuer_slots: int) -> list[str]:
    """Names of the agent axis: pursuer_0..pursuer_{U-1}, evader_0."""
    return [f"pursuer_{i}" for i in range(n_pursuer_slots)] + ["evader_0"]


def build_world(cfg: ScenarioConfig, pursuer_pos_m, pursuer_speed_m_s, pursuer_heading_rad,
                evader_pos_m, evader_speed_m_s: float, evader_heading_rad: float,
                pa_center_m, pa_radius_m: float | None = None, nfz_center_m=(), nfz_radius_m=(),
                pursuer_alive=None, step: int = 0) -> World:
    """One world (B = 1) from plain values in ENU SI units, padded to the config's slot counts.

    For hand-built test worlds and for the bridge, which assembles a world from telemetry. Encirclement slots are
    assigned as at reset; reassign or copy them when continuing an episode.
    """
    U, K = cfg.n_pursuer_slots, cfg.n_nfz
    p_pos = np.asarray(pursuer_pos_m, dtype=np.float64).reshape(-1, 2)
    n = len(p_pos)
    if n > U:
        raise ValueError(f"{n} pursuers given but the scenario has only {U} slots (n_pursuer_slots)")
    nfz_c = np.asarray(nfz_center_m, dtype=np.float64).reshape(-1, 2)
    nfz_r = np.asarray(nfz_radius_m, dtype=np.float64).reshape(-1)
    if len(nfz_c) != len(nfz_r):
        raise ValueError(f"{len(nfz_c)} NFZ centres but {len(nfz_r)} radii")
    K = max(K, len(nfz_c))
    A = U + 1
    pos = np.zeros((1, A, 2))
    pos[0, :n] = p_pos
    pos[0, -1] = evader_pos_m
    speed = np.zeros((1, A))
    speed[0, :n] = pursuer_speed_m_s
    speed[0, -1] = evader_speed_m_s
    heading = np.zeros((1, A))
    heading[0, :n] = pursuer_heading_rad
    heading[0, -1] = evader_heading_rad
    present = np.zeros((1, A), bool)
    present[0, :n] = True
    present[0, -1] = True
    alive = present.copy()
    if pursuer_alive is not None:
        alive[0, :n] = np.asarray(pursuer_alive, dtype=bool)
    nfz_center = np.zeros((1, K, 2))
    nfz_center[0, :len(nfz_c)] = nfz_c
    nfz_radius = np.zeros((1, K))
    nfz_radius[0, :len(nfz_r)] = nfz_r
    nfz_present = np.zeros((1, K), bool)
    nfz_present[0, :len(nfz_r)] = True
    world = World(
        pos_m=pos, speed_m_s=speed, heading_rad=heading, alive=alive, present=present,
        slot=np.full((1, A), -1, dtype=np.int64), n_slots=np.zeros(1, dtype=np.int64),
        pa_center_m=np.asarray(pa_center_m, dtype=np.float64).reshape(1, 2),
        pa_radius_m=np.array([cfg.pa_radius_m if pa_radius_m is None else pa_radius_m], dtype=np.float64),
        nfz_center_m=nfz_center, nfz_radius_m=nfz_radius, nfz_present=nfz_present,
        step=np.array([step], dtype=np.int64), outcome=np.zeros(1, dtype=np.int8),
    )
    slot, n_slots = assigned_slots(world.pos_m, world.alive, world.pa_center_m)
    return world.replace(slot=slot, n_slots=n_slots)

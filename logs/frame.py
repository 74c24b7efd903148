"""One world of a batch, as plain arrays: what every sink (MCAP, Rerun) draws and what replay rebuilds.

`WorldFrame.from_world(world, index, sim_time_s)` takes row `index` of a batched `sim.world.World`;
`to_json()` / `from_json()` are the exact round trip used by the `/world/state` channel. `events_between`
names what happened between two frames (a UAV lost, the episode ended, a new episode began).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.world import Outcome, World

OUTCOME_NAMES = {int(o): o.name.lower() for o in Outcome}
OUTCOME_BY_NAME = {name: code for code, name in OUTCOME_NAMES.items()}


@dataclass(frozen=True)
class WorldFrame:
    """A single world at one instant (ENU, metres, radians). Agent axis A: pursuer slots, then the enemy."""

    sim_time_s: float
    step: int
    world_index: int
    pos_m: np.ndarray           # [A, 2] float64
    speed_m_s: np.ndarray       # [A] float64
    heading_rad: np.ndarray     # [A] float64, ENU, CCW from east
    alive: np.ndarray           # [A] bool
    present: np.ndarray         # [A] bool
    slot: np.ndarray            # [A] int64, -1 if none
    n_slots: int
    pa_center_m: np.ndarray     # [2]
    pa_radius_m: float
    nfz_center_m: np.ndarray    # [K, 2]
    nfz_radius_m: np.ndarray    # [K]
    nfz_present: np.ndarray     # [K] bool
    outcome: int                # an Outcome code

    @property
    def n_agents(self) -> int:
        return self.pos_m.shape[0]

    @property
    def evader(self) -> int:
        return self.pos_m.shape[0] - 1

    @property
    def outcome_name(self) -> str:
        return OUTCOME_NAMES.get(int(self.outcome), f"unknown_{int(self.outcome)}")

    @classmethod
    def from_world(cls, world: World, index: int, sim_time_s: float) -> "WorldFrame":
        """Row `index` of a batched world, copied (the frame does not alias the world's arrays)."""
        return _unpack_frame(*frame_fields(world, index, sim_time_s))

    def to_world(self) -> World:
        """A one-world batch holding exactly this frame (the dtypes of `sim.world.World`)."""
        return World(pos_m=self.pos_m[None].copy(), speed_m_s=self.speed_m_s[None].copy(),
                     heading_rad=self.heading_rad[None].copy(), alive=self.alive[None].copy(),
                     present=self.present[None].copy(), slot=self.slot[None].copy(),
                     n_slots=np.array([self.n_slots], np.int64), pa_center_m=self.pa_center_m[None].copy(),
                     pa_radius_m=np.array([self.pa_radius_m], np.float64),
                     nfz_center_m=self.nfz_center_m[None].copy(), nfz_radius_m=self.nfz_radius_m[None].copy(),
                     nfz_present=self.nfz_present[None].copy(), step=np.array([self.step], np.int64),
                     outcome=np.array([self.outcome], np.int8))

    @staticmethod
    def stack(frames: list["WorldFrame"]) -> World:
        """A batch of worlds, row i holding frames[i] (as `World.concat([f.to_world() for f in frames])`; the
        frames must have the same numbers of agents and zones)."""
        return World(pos_m=np.stack([f.pos_m for f in frames]), speed_m_s=np.stack([f.speed_m_s for f in frames]),
                     heading_rad=np.stack([f.heading_rad for f in frames]),
                     alive=np.stack([f.alive for f in frames]), present=np.stack([f.present for f in frames]),
                     slot=np.stack([f.slot for f in frames]),
                     n_slots=np.array([f.n_slots for f in frames], np.int64),
                     pa_center_m=np.stack([f.pa_center_m for f in frames]),
                     pa_radius_m=np.array([f.pa_radius_m for f in frames], np.float64),
                     nfz_center_m=np.stack([f.nfz_center_m for f in frames]),
                     nfz_radius_m=np.stack([f.nfz_radius_m for f in frames]),
                     nfz_present=np.stack([f.nfz_present for f in frames]),
                     step=np.array([f.step for f in frames], np.int64),
                     outcome=np.array([f.outcome for f in frames], np.int8))

    @staticmethod
    def from_fields(fields: tuple) -> "WorldFrame":
        """The frame of `frame_fields(...)` or `frame.fields()`."""
        return _unpack_frame(*fields)

    def fields(self) -> tuple:
        """The frame as plain data: `_unpack_frame(*frame.fields())` is the same frame (see `frame_fields`)."""
        blob = b"".join((self.pos_m.tobytes(), self.speed_m_s.tobytes(), self.heading_rad.tobytes(),
                         self.slot.tobytes(), self.nfz_center_m.tobytes(), self.nfz_radius_m.tobytes(),
                         self.pa_center_m.tobytes(), self.alive.tobytes(), self.present.tobytes(),
                         self.nfz_present.tobytes()))
        return (self.sim_time_s, self.step, self.world_index, self.n_slots, self.pa_radius_m, self.outcome,
                self.pos_m.shape[0], self.nfz_radius_m.shape[0], blob)

    def __reduce__(self):
        """Pickled compactly: the arrays as one bytes blob."""
        return _unpack_frame, self.fields()

    def to_json(self) -> dict:
        """The `swarm.WorldState` body (see docs/LOG_SCHEMA.md)."""
        return {
            "sim_time_s": self.sim_time_s, "step": self.step, "world_index": self.world_index,
            "pos_m": self.pos_m.tolist(), "speed_m_s": self.speed_m_s.tolist(),
            "heading_rad": self.heading_rad.tolist(), "alive": self.alive.tolist(),
            "present": self.present.tolist(), "slot": self.slot.tolist(), "n_slots": self.n_slots,
            "pa_center_m": self.pa_center_m.tolist(), "pa_radius_m": self.pa_radius_m,
            "nfz_center_m": self.nfz_center_m.tolist(), "nfz_radius_m": self.nfz_radius_m.tolist(),
            "nfz_present": self.nfz_present.tolist(), "outcome": self.outcome_name,
        }

    @classmethod
    def from_json(cls, body: dict) -> "WorldFrame":
        return cls(
            sim_time_s=float(body["sim_time_s"]), step=int(body["step"]), world_index=int(body["world_index"]),
            pos_m=np.asarray(body["pos_m"], np.float64).reshape(-1, 2),
            speed_m_s=np.asarray(body["speed_m_s"], np.float64),
            heading_rad=np.asarray(body["heading_rad"], np.float64),
            alive=np.asarray(body["alive"], bool), present=np.asarray(body["present"], bool),
            slot=np.asarray(body["slot"], np.int64), n_slots=int(body["n_slots"]),
            pa_center_m=np.asarray(body["pa_center_m"], np.float64),
            pa_radius_m=float(body["pa_radius_m"]),
            nfz_center_m=np.asarray(body["nfz_center_m"], np.float64).reshape(-1, 2),
            nfz_radius_m=np.asarray(body["nfz_radius_m"], np.float64),
            nfz_present=np.asarray(body["nfz_present"], bool),
            outcome=OUTCOME_BY_NAME.get(body["outcome"], -1),
        )


def _bytes_as(values: np.ndarray, dtype) -> bytes:
    return values.tobytes() if values.dtype == dtype else values.astype(dtype).tobytes()


def frame_fields(world: World, index: int, sim_time_s: float) -> tuple:
    """`WorldFrame.from_world(world, index, sim_time_s).fields()` without building the frame: row `index` as
    (sim_time_s, step, world_index, n_slots, pa_radius_m, outcome, A, K, blob); blob layout: see `_unpack_frame`."""
    if not 0 <= index < world.batch_size:
        raise IndexError(f"world index {index} outside batch of {world.batch_size}")
    i, f64 = index, np.float64
    blob = b"".join((_bytes_as(world.pos_m[i], f64), _bytes_as(world.speed_m_s[i], f64),
                     _bytes_as(world.heading_rad[i], f64), _bytes_as(world.slot[i], np.int64),
                     _bytes_as(world.nfz_center_m[i], f64), _bytes_as(world.nfz_radius_m[i], f64),
                     _bytes_as(world.pa_center_m[i], f64), _bytes_as(world.alive[i], np.bool_),
                     _bytes_as(world.present[i], np.bool_), _bytes_as(world.nfz_present[i], np.bool_)))
    return (float(sim_time_s), int(world.step[i]), int(i), int(world.n_slots[i]), float(world.pa_radius_m[i]),
            int(world.outcome[i]), world.pos_m.shape[1], world.nfz_radius_m.shape[1], blob)


def may_have_events(prev: tuple | None, cur: tuple) -> bool:
    """False only where `events_between` of the two frames (as `frame_fields`) is certainly empty: the same
    shapes, the step not reset, the same alive flags and the same outcome."""
    if prev is None or prev[6:8] != cur[6:8] or cur[1] < prev[1] or cur[1] == 0 and prev[1] != 0 \
            or prev[5] != cur[5]:
        return True
    A, K = cur[6], cur[7]
    at = 8 * (5 * A + 3 * K + 2)          # the alive flags in the blob
    return prev[8][at:at + A] != cur[8][at:at + A]


def _unpack_frame(sim_time_s, step, world_index, n_slots, pa_radius_m, outcome, A, K, blob) -> WorldFrame:
    """The inverse of `WorldFrame.__reduce__`. Layout: pos 2A, speed A, heading A (float64), slot A (int64),
    nfz centre 2K, nfz radius K, pa centre 2 (float64), then alive A, present A, nfz_present K (bool)."""
    head = np.frombuffer(blob, np.float64, 4 * A)
    slot = np.frombuffer(blob, np.int64, A, offset=8 * 4 * A)
    tail = np.frombuffer(blob, np.float64, 3 * K + 2, offset=8 * 5 * A)
    flags = np.frombuffer(blob, bool, 2 * A + K, offset=8 * (5 * A + 3 * K + 2))
    return WorldFrame(sim_time_s=sim_time_s, step=step, world_index=world_index,
                      pos_m=head[:2 * A].reshape(A, 2).copy(), speed_m_s=head[2 * A:3 * A].copy(),
                      heading_rad=head[3 * A:].copy(), alive=flags[:A].copy(), present=flags[A:2 * A].copy(),
                      slot=slot.copy(), n_slots=n_slots, pa_center_m=tail[3 * K:].copy(), pa_radius_m=pa_radius_m,
                      nfz_center_m=tail[:2 * K].reshape(K, 2).copy(), nfz_radius_m=tail[2 * K:3 * K].copy(),
                      nfz_present=flags[2 * A:].copy(), outcome=outcome)


@dataclass(frozen=True)
class Event:
    """Something that happened at one instant: kind is lost | captured | breached | timeout | evader_lost |
    episode_start; agent is the agent index (-1 for the whole world); where_m the ENU position it happened at."""

    kind: str
    agent: int
    where_m: tuple[float, float]
    sim_time_s: float

    def text(self) -> str:
        who = "world" if self.agent < 0 else f"agent {self.agent}"
        return f"{self.kind} ({who}) at ({self.where_m[0]:.1f}, {self.where_m[1]:.1f}) m, t = {self.sim_time_s:.2f} s"


def events_between(prev: WorldFrame | None, cur: WorldFrame) -> list[Event]:
    """Events that turn `prev` into `cur` (prev None: the first frame of a run starts an episode)."""
    t = cur.sim_time_s
    if prev is None or cur.step < prev.step or cur.step == 0 and prev.step != 0:
        return [Event("episode_start", -1, tuple(cur.pa_center_m.tolist()), t)]
    events = []
    if prev.alive.tobytes() != cur.alive.tobytes():      # the usual step: nobody lost, nothing to look for
        for a in np.flatnonzero(prev.alive & ~cur.alive & cur.present):
            events.append(Event("lost", int(a), tuple(cur.pos_m[a].tolist()), t))
    if prev.outcome == Outcome.RUNNING and cur.outcome != Outcome.RUNNING:
        events.append(Event(cur.outcome_name, -1, tuple(cur.pos_m[cur.evader].tolist()), t))
    return events


# -- a world step on the way to the writer process -----------------------------------------------------------
# Plain tuples, bytes and numbers pickle several times faster than the objects (a frame's __reduce__, Event
# dataclasses, numpy arrays): the run's process pays the pickling, the writer process the unpickling.

def _array_wire(values: np.ndarray | None):
    return None if values is None else (values.tobytes(), values.shape, values.dtype.str)


def _array_unwire(wire):
    return None if wire is None else np.frombuffer(wire[0], np.dtype(wire[2])).reshape(wire[1])


def pack_step(fields: tuple, t_ns: int, events: list[Event], size_m: tuple[float, float], obs, actions,
              rewards, observe_in_writer: bool = False) -> tuple:
    """The `world` item of one step, as plain data: ("world", frame fields (`frame_fields`, `WorldFrame.fields`),
    t_ns, events, size_m, obs, actions, rewards, observe_in_writer); obs, actions and rewards are arrays or None;
    observe_in_writer: the writer computes the step's observations (obs is None then). `unpack_step` gives back
    the objects."""
    return ("world", fields, t_ns,
            [(ev.kind, ev.agent, ev.where_m, ev.sim_time_s) for ev in events], size_m,
            _array_wire(obs), _array_wire(actions), _array_wire(rewards), bool(observe_in_writer))


def unpack_step(item: tuple) -> tuple:
    """("world", WorldFrame, t_ns, [Event], size_m, obs, actions, rewards, observe_in_writer) of a `pack_step`
    item (arrays read-only)."""
    _, fields, t_ns, events, size_m, obs, actions, rewards, observe_in_writer = item
    return ("world", _unpack_frame(*fields), t_ns, [Event(*ev) for ev in events], size_m,
            _array_unwire(obs), _array_unwire(actions), _array_unwire(rewards), observe_in_writer)


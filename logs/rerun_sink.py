"""The Rerun picture of a run: battlefield to scale, PA and NFZs, each UAV with heading, trail and radar fan,
the encirclement circle, capture/breach markers, reward and training curves.

One explicit `rr.RecordingStream` per run (never the global recording). Timelines: `sim_time` (duration, the
run's sim clock), `wall_time` (timestamp), `step` (episode step) and, for training, `generation`. Styling
(colours, sizes, labels, series names) is logged once, statically; only geometry is logged per step.

    sink = RerunSink.create("demo", rrd_path="runs/demo/run.rrd")          # or spawn=True / connect_url=...
    sink.log_frame(WorldFrame.from_world(world, 0, t), cfg, wall_time_s=time.time())
    sink.close()
"""

from __future__ import annotations

import math
import time
import uuid
from collections import deque
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from logs import style
from logs.frame import Event, WorldFrame, events_between
from sim.config import ScenarioConfig

APP_ID = "swarm"
_FAN_POINTS = 16
_CIRCLE_POINTS = 48


def _circle(center, radius: float, n: int = _CIRCLE_POINTS) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * math.pi, n + 1)
    return np.stack([center[0] + radius * np.cos(a), center[1] + radius * np.sin(a)], axis=1)


def _fan(pos, heading: float, range_m: float, half_angle: float) -> np.ndarray:
    a = heading + np.linspace(-half_angle, half_angle, _FAN_POINTS)
    arc = np.stack([pos[0] + range_m * np.cos(a), pos[1] + range_m * np.sin(a)], axis=1)
    return np.vstack([pos, arc, pos])


def blueprint(cfg: ScenarioConfig) -> rrb.Blueprint:
    """The battlefield view (to scale, north up) beside reward/training curves and the event log.

    The view's origin is the root, so the y mirror logged at `world` (Rerun's 2D +y is down) puts north up;
    the view's bounds are therefore in mirrored coordinates."""
    margin = 0.05 * max(cfg.width_m, cfg.height_m)
    bounds = rrb.VisualBounds2D(x_range=[-margin, cfg.width_m + margin], y_range=[-cfg.height_m - margin, margin])
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(origin="/", contents="/world/**", name="battlefield (ENU, m, north up)",
                              visual_bounds=bounds, background=[20, 20, 28]),
            rrb.Vertical(rrb.TimeSeriesView(origin="/charts/reward", name="reward per step"),
                         rrb.TimeSeriesView(origin="/charts/train", name="training"),
                         rrb.TextLogView(origin="/events", name="events")),
            column_shares=[3, 1]),
        rrb.TimePanel(timeline="sim_time", play_state="following"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"))


class RerunSink:
    """Logs WorldFrames and metrics to one recording stream."""

    def __init__(self, recording: rr.RecordingStream | None, trail_steps: int = style.TRAIL_STEPS,
                 spec: dict | None = None):
        self._rec = recording
        self._spec = spec                 # how to create the recording, until it is created
        self._moved = False               # handed to a run log's writer process (`take_spec`)
        self._trail_steps = trail_steps
        self._trails: dict[int, deque] = {}
        self._styled_agents: set[int] = set()
        self._styled_world = False
        self._prev: WorldFrame | None = None
        self._reward_names: list[str] = []
        self._cols = _Columns()

    @classmethod
    def create(cls, run_name: str, *, rrd_path: str | Path | None = None, connect_url: str | None = None,
               spawn: bool = False, cfg: ScenarioConfig | None = None) -> "RerunSink":
        """A new recording (its own id) sent to a file, a viewer at a gRPC URL, a spawned viewer, or several.

        The recording stream is created at first use. Passed to `RunLog.open` before that, the sink moves to the
        run log's writer process (`take_spec`): the picture is drawn there, off the control loop, from the same
        frames, and `RunLog.close` returns once the recording is complete."""
        spec = {"run_name": run_name, "rrd_path": None if rrd_path is None else str(rrd_path),
                "connect_url": connect_url, "spawn": bool(spawn), "cfg": cfg,
                "recording_id": f"{run_name}-{uuid.uuid4().hex[:8]}"}
        return cls(None, spec=spec)

    @classmethod
    def from_spec(cls, spec: dict) -> "RerunSink":
        sink = cls(None, spec=spec)
        sink.rec  # noqa: B018 - create it now
        return sink

    def take_spec(self) -> dict | None:
        """The recording's spec, handing the sink over (this object then logs nothing); None once it is in use."""
        if self._rec is not None or self._spec is None:
            return None
        self._moved = True
        return self._spec

    @property
    def rec(self) -> rr.RecordingStream:
        if self._rec is None:
            if self._moved:
                raise RuntimeError("this Rerun sink was handed to a run log's writer process")
            self._open(**self._spec)
        return self._rec

    def _open(self, run_name: str, rrd_path: str | None, connect_url: str | None, spawn: bool,
              cfg: ScenarioConfig | None, recording_id: str) -> None:
        rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
        sinks = []
        if rrd_path is not None:
            Path(rrd_path).parent.mkdir(parents=True, exist_ok=True)
            sinks.append(rr.FileSink(str(rrd_path)))
        if connect_url is not None:
            sinks.append(rr.GrpcSink(connect_url))
        bp = blueprint(cfg) if cfg is not None else None
        if spawn:
            rec.spawn(connect=not sinks, default_blueprint=bp)
            if sinks:
                sinks.append(rr.GrpcSink())
        if sinks:
            rec.set_sinks(*sinks, default_blueprint=bp)
        self._rec = rec
        if cfg is not None:
            self.style_world(cfg)

    # -- static styling -------------------------------------------------------------------------------
    def style_world(self, cfg: ScenarioConfig) -> None:
        """Battlefield, north-up transform and every class's colours, logged once, statically."""
        if self._styled_world:
            return
        self._styled_world = True
        rec = self.rec
        rec.send_blueprint(blueprint(cfg))
        # Rerun's 2D views put +y down; ENU has +y north, so the world is mirrored once, here.
        rec.log("world", rr.Transform3D(mat3x3=[[1, 0, 0], [0, -1, 0], [0, 0, 1]]), static=True)
        w, h = cfg.width_m, cfg.height_m
        rec.log("world/battlefield", rr.LineStrips2D([[[0, 0], [w, 0], [w, h], [0, h], [0, 0]]],
                                                     colors=[style.BATTLEFIELD_RGBA], radii=[0.8], draw_order=1),
                static=True)
        rec.log("world/pa", rr.Points2D.from_fields(colors=[style.PA_RGBA], draw_order=2), static=True)
        rec.log("world/nfz", rr.Points2D.from_fields(colors=[style.NFZ_RGBA], draw_order=3), static=True)
        rec.log("world/encircle", rr.LineStrips2D.from_fields(colors=[style.ENCIRCLE_RGBA], radii=[0.6],
                                                               draw_order=6), static=True)
        rec.log("world/events/captured", rr.Points2D.from_fields(colors=[style.CAPTURE_RGBA],
                                                                 radii=[style.MARKER_RADIUS_M], labels=["capture"],
                                                                 draw_order=9), static=True)
        rec.log("world/events/breached", rr.Points2D.from_fields(colors=[style.BREACH_RGBA],
                                                                 radii=[style.MARKER_RADIUS_M], labels=["breach"],
                                                                 draw_order=9), static=True)
        rec.log("world/events/lost", rr.Points2D.from_fields(colors=[style.LOST_RGBA], radii=[4.0], draw_order=19),
                static=True)
        for name, rgba in (("success_rate", (40, 200, 80, 255)), ("fitness_max", (40, 120, 255, 255)),
                           ("fitness_mean", (120, 180, 255, 255))):
            rec.log(f"charts/train/{name}", rr.SeriesLines(colors=[rgba], names=[name.replace("_", " ")]), static=True)

    def _style_agent(self, a: int, is_evader: bool) -> None:
        if a in self._styled_agents:
            return
        self._styled_agents.add(a)
        rgba = style.EVADER_RGBA if is_evader else style.PURSUER_RGBA
        name = "evader_0" if is_evader else f"pursuer_{a}"
        base = f"world/uav/{a}"
        rec = self.rec
        rec.log(base, rr.Points2D.from_fields(colors=[rgba], radii=[style.UAV_RADIUS_M], labels=[name],
                                              show_labels=False, draw_order=10), static=True)
        rec.log(f"{base}/heading", rr.Arrows2D.from_fields(colors=[rgba], radii=[1.2], draw_order=11), static=True)
        rec.log(f"{base}/trail", rr.LineStrips2D.from_fields(colors=[(*rgba[:3], 140)], radii=[0.7], draw_order=5),
                static=True)
        if not is_evader:
            rec.log(f"{base}/radar", rr.LineStrips2D.from_fields(colors=[style.RADAR_RGBA], radii=[0.4],
                                                                 draw_order=4), static=True)
        series = "evader_0" if is_evader else f"pursuer_{a}"
        rec.log(f"charts/reward/{series}", rr.SeriesLines(colors=[rgba if is_evader else _shade(a)], names=[series]),
                static=True)

    # -- per step ----------------------------------------------------------------------------------------
    def set_time(self, sim_time_s: float, wall_time_s: float | None, step: int | None = None) -> None:
        self.rec.set_time("sim_time", duration=sim_time_s)
        if wall_time_s is not None:
            self.rec.set_time("wall_time", timestamp=wall_time_s)
        if step is not None:
            self.rec.set_time("step", sequence=step)

    def log_frame(self, frame: WorldFrame, cfg: ScenarioConfig, wall_time_s: float | None = None,
                  events: list[Event] | None = None, rewards: list[float] | None = None) -> None:
        """One world instant. `events` default to those found against the previous frame.

        The geometry goes to a column buffer (`_Columns`): one `send_columns` call per entity every
        `COLUMN_FRAMES` frames or `COLUMN_FLUSH_S` seconds, instead of ~35 log calls per frame. Events and clears
        are logged at once; Rerun orders everything by its timelines, so the picture is the same."""
        self.style_world(cfg)
        if events is None:
            events = events_between(self._prev, frame)
        self._prev = frame
        rec = self.rec
        self.set_time(frame.sim_time_s, wall_time_s, frame.step)
        cols = self._cols
        cols.at(frame.sim_time_s, wall_time_s, frame.step)
        if any(e.kind == "episode_start" for e in events):
            self._trails.clear()
            rec.log("world/events", rr.Clear(recursive=True))
        cols.add("world/pa", rr.Points2D, positions=frame.pa_center_m[None], radii=[frame.pa_radius_m])
        live = frame.nfz_present
        cols.add("world/nfz", rr.Points2D, positions=frame.nfz_center_m[live], radii=frame.nfz_radius_m[live])
        ev = frame.evader
        if frame.alive[ev]:
            cols.add_strip("world/encircle", _circle(frame.pos_m[ev], cfg.encircle_radius_m))
        present = np.flatnonzero(frame.present).tolist()
        for a in present:
            self._log_agent(frame, cfg, a)
        for e in events:
            self._log_event(e)
        if rewards is not None:
            for a in present:
                cols.add(f"charts/reward/{'evader_0' if a == ev else f'pursuer_{a}'}", rr.Scalars,
                         scalars=[float(rewards[a])])
        cols.frame_done(rec)

    def _log_agent(self, frame: WorldFrame, cfg: ScenarioConfig, a: int) -> None:
        is_evader = a == frame.evader
        self._style_agent(a, is_evader)
        base = f"world/uav/{a}"
        if not frame.alive[a]:
            if self._trails.pop(a, None) is not None:
                self.rec.log(base, rr.Clear(recursive=True))
            return
        pos, heading = frame.pos_m[a], float(frame.heading_rad[a])
        trail = self._trails.setdefault(a, deque(maxlen=self._trail_steps))
        if not trail or not np.array_equal(trail[-1], pos):
            trail.append(pos.copy())
        direction = style.HEADING_LENGTH_M * np.array([[math.cos(heading), math.sin(heading)]])
        cols = self._cols
        cols.add(base, rr.Points2D, positions=pos[None])
        cols.add(f"{base}/heading", rr.Arrows2D, origins=pos[None], vectors=direction)
        if len(trail) > 1:
            cols.add_strip(f"{base}/trail", np.asarray(trail))
        if not is_evader:
            cols.add_strip(f"{base}/radar", _fan(pos, heading, cfg.radar_range_m, cfg.radar_half_angle_rad))

    def _log_event(self, e: Event) -> None:
        level = {"lost": "WARN", "breached": "WARN"}.get(e.kind, "INFO")
        self.rec.log("events", rr.TextLog(e.text(), level=level))
        if e.kind in ("captured", "breached"):
            self.rec.log(f"world/events/{e.kind}", rr.Points2D(positions=[e.where_m]))
        elif e.kind == "lost":
            self.rec.log(f"world/events/lost/{e.agent}", rr.Points2D(positions=[e.where_m], colors=[style.LOST_RGBA],
                                                                     radii=[4.0]))

    # -- training --------------------------------------------------------------------------------------
    def log_metrics(self, body: dict, wall_time_s: float | None = None) -> None:
        """One `swarm.TrainMetrics` body on the `generation` timeline (wall_time_s: epoch seconds, default now)."""
        rec = self.rec
        rec.set_time("generation", sequence=int(body["generation"]))
        rec.set_time("wall_time", timestamp=time.time() if wall_time_s is None else wall_time_s)
        if body.get("success_rate") is not None:
            rec.log("charts/train/success_rate", rr.Scalars(body["success_rate"]))
        fitness = body.get("fitness") or []
        if fitness:
            rec.log("charts/train/fitness_max", rr.Scalars(max(fitness)))
            rec.log("charts/train/fitness_mean", rr.Scalars(sum(fitness) / len(fitness)))
        for name, value in {**body.get("losses", {}), **body.get("scalars", {})}.items():
            rec.log(f"charts/train/{name}", rr.Scalars(value))

    def log_text(self, text: str, level: str = "INFO") -> None:
        self.rec.log("events", rr.TextLog(text, level=level))

    def close(self) -> None:
        """Flush and disconnect (nothing to do for a sink handed to a run log: the run log closes it)."""
        if self._moved:
            return
        rec = self.rec
        self._cols.flush(rec)
        rec.flush()
        rec.disconnect()


COLUMN_FRAMES = 32       # frames buffered per send_columns call ...
COLUMN_FLUSH_S = 0.25    # ... or this many wall seconds, whichever comes first (a live viewer lags at most this)


class _Columns:
    """Per-step geometry buffered by entity, sent as columns: rows (one per frame the entity was logged in) of
    one archetype's components, with their own sim_time / wall_time / step columns."""

    def __init__(self):
        self._t: tuple = (0.0, None, 0)
        self._rows: dict[str, list] = {}     # path -> [archetype, times, {component: [row arrays]}, lengths]
        self._frames = 0
        self._last_flush = time.monotonic()

    def at(self, sim_time_s: float, wall_time_s: float | None, step: int) -> None:
        self._t = (float(sim_time_s), wall_time_s, int(step))

    def add(self, path: str, archetype, **components) -> None:
        entry = self._rows.get(path)
        if entry is None:
            entry = self._rows[path] = [archetype, [], {k: [] for k in components}, []]
        entry[1].append(self._t)
        n = None
        for k, v in components.items():
            v = np.asarray(v)
            entry[2][k].append(v)
            n = len(v) if n is None else n
        entry[3].append(n)

    def add_strip(self, path: str, points: np.ndarray) -> None:
        """A row holding one line strip."""
        entry = self._rows.get(path)
        if entry is None:
            entry = self._rows[path] = [rr.LineStrips2D, [], {"strips": []}, []]
        entry[1].append(self._t)
        entry[2]["strips"].append(np.asarray(points))
        entry[3].append(1)

    def frame_done(self, rec: rr.RecordingStream) -> None:
        self._frames += 1
        if self._frames >= COLUMN_FRAMES or time.monotonic() - self._last_flush >= COLUMN_FLUSH_S:
            self.flush(rec)

    def flush(self, rec: rr.RecordingStream) -> None:
        for path, (archetype, times, components, lengths) in self._rows.items():
            sim, wall, step = zip(*times)
            indexes = [rr.TimeColumn("sim_time", duration=np.asarray(sim)),
                       rr.TimeColumn("step", sequence=np.asarray(step, np.int64))]
            if all(w is not None for w in wall):
                indexes.append(rr.TimeColumn("wall_time", timestamp=np.asarray(wall, np.float64)))
            if archetype is rr.LineStrips2D:
                columns = archetype.columns(strips=components["strips"])
            else:
                columns = archetype.columns(**{k: np.concatenate(v) for k, v in components.items()})
                if any(n != 1 for n in lengths):
                    columns = columns.partition(lengths)
            rec.send_columns(path, indexes=indexes, columns=columns)
        self._rows.clear()
        self._frames = 0
        self._last_flush = time.monotonic()


def _shade(a: int) -> tuple[int, int, int, int]:
    """Distinct blues for pursuer reward curves."""
    k = (a % 6) / 6.0
    return (int(40 + 120 * k), int(120 + 80 * k), 255, 255)

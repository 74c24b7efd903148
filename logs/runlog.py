"""`RunLog`: the per-run logging API every command calls (one MCAP file per run, optionally a live Rerun sink).

    from logs import RunLog, run_metadata
    meta = run_metadata("demo", cfg, seed=7, policy="scripted")
    with RunLog.open("runs/demo/run.mcap", meta, cfg=cfg) as log:
        log.log_world(world, cfg, sim_time_s=t, obs=obs, actions=actions, rewards=rewards)   # world row 0
        log.log_mavlink(frame_bytes, "from_vehicle", sysid=2)          # receive time = now
        log.log_mavlink_frames([frame, frame, ...], "from_vehicle", t_ns=t)  # one read's frames, one call
        log.log_telemetry(2, "GLOBAL_POSITION_INT", {"lat": ..., ...}, time_s=t)
        log.log_setpoint(2, "SET_POSITION_TARGET_LOCAL_NED", {"vn_m_s": 1.0, ...}, time_s=t)
        log.log_link_event(2, "lost", "no HEARTBEAT for 1.5 s", time_s=t)
        log.log_metrics({"generation": 3, "fitness": [...], "elite": 1, "success_rate": 0.4, "losses": {...}})

Every call returns at once: it enqueues plain data (a world step as copied numpy rows) on a bounded queue, and a
writer process serialises, compresses and writes it (see `logs.writer`). A full queue drops and counts messages; `stats()` reports the counts and they are written
to the run-end metadata. Batched worlds: `log_world` logs row `index` (the run's `world_index`, default 0).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from mcap_protobuf.schema import build_file_descriptor_set

from logs import foxglove_msgs as fox
from logs import schemas as S
from logs.frame import Event, WorldFrame, events_between, frame_fields, may_have_events, pack_step
from logs.writer import McapRunWriter
from sim.config import ScenarioConfig
from sim.world import World


def _row(values: np.ndarray | None, index: int, batched_ndim: int) -> np.ndarray | None:
    """Row `index` of a batched array (or the array itself if it is already one world's), copied."""
    if values is None:
        return None
    values = np.asarray(values)
    return (values[index] if values.ndim == batched_ndim else values).copy()


class RunLog:
    """One run's log. Use `RunLog.open(...)`; close it (or use `with`) to write the summary and footer."""

    def __init__(self, writer: McapRunWriter, cfg: ScenarioConfig | None, world_index: int, rerun_sink=None):
        self._w = writer
        self._write_frame = writer.write_frame   # the hot path of a bridge run, looked up once
        self._cfg = cfg
        self.world_index = int(world_index)
        self._rerun = rerun_sink
        self._prev_fields: tuple | None = None    # the last step logged, as frame_fields
        self._n_world_frames = 0
        self._json_schema: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._proto_schema: dict[str, int] = {}
        self._t0_wall_s = time.time()
        self._sent_cfg: ScenarioConfig | None = None
        self._mavlink: dict[tuple, int] = {}     # (sysid, direction) -> channel id
        self._rerun_in_writer = False
        self._telemetry: dict[int, int] = {}     # sysid -> channel id

    @classmethod
    def open(cls, path: str | Path, metadata: dict[str, str], *, cfg: ScenarioConfig | None = None,
             world_index: int = 0, queue_max: int = 200_000, flush_interval_s: float = 1.0,
             rerun_sink=None, process: bool = True) -> "RunLog":
        """Create the file, write the `swarm.run` metadata record and register the fixed channels.
        process=False: serialise in a thread of this process instead of a writer process. A `RerunSink` not yet
        in use moves to the writer process (its recording is complete when `close` returns); one already in use
        stays in this process."""
        writer = McapRunWriter(path, queue_max=queue_max, flush_interval_s=flush_interval_s, process=process)
        writer.add_metadata(S.METADATA_RUN, metadata)
        spec = rerun_sink.take_spec() if process and rerun_sink is not None else None
        if spec is not None:             # the picture is drawn by the writer process, from the same frames
            writer.add_rerun(spec)
            rerun_sink = None
        log = cls(writer, cfg, world_index, rerun_sink)
        log._rerun_in_writer = spec is not None
        for topic, name in ((S.T_WORLD_STATE, "swarm.WorldState"), (S.T_WORLD_EVENTS, "swarm.WorldEvent"),
                            (S.T_OBSERVATIONS, "swarm.Observations"), (S.T_ACTIONS, "swarm.Actions"),
                            (S.T_REWARDS, "swarm.Rewards"), (S.T_SETPOINTS, "swarm.Setpoint"),
                            (S.T_LINK_EVENTS, "swarm.LinkEvent"), (S.T_TRAIN_METRICS, "swarm.TrainMetrics"),
                            (S.T_EVAL, "swarm.EvalSummary")):
            log._json_channel(topic, name)
        for topic, kind in ((S.T_SCENE, "scene"), (S.T_POSES, "poses"), (S.T_TRANSFORMS, "transforms"),
                            (S.T_LOG, "log")):
            log._proto_channel(topic, fox.PROTO_TYPES[kind])
        return log

    @property
    def path(self) -> Path:
        return self._w.path

    # -- channels --------------------------------------------------------------------------------------
    def _json_channel(self, topic: str, schema_name: str, metadata: dict[str, str] | None = None) -> int:
        if topic not in self._channels:
            if schema_name not in self._json_schema:
                self._json_schema[schema_name] = self._w.add_schema(schema_name, "jsonschema",
                                                                    S.schema_bytes(schema_name))
            meta = {"schema_version": str(S.LOG_SCHEMA_VERSION), **(metadata or {})}
            self._channels[topic] = self._w.add_channel(topic, "json", self._json_schema[schema_name], meta)
        return self._channels[topic]

    def _proto_channel(self, topic: str, msg_type: type) -> int:
        name = msg_type.DESCRIPTOR.full_name
        if name not in self._proto_schema:
            data = build_file_descriptor_set(msg_type).SerializeToString()
            self._proto_schema[name] = self._w.add_schema(name, "protobuf", data)
        meta = {"schema_version": str(S.LOG_SCHEMA_VERSION)}
        self._channels[topic] = self._w.add_channel(topic, "protobuf", self._proto_schema[name], meta)
        return self._channels[topic]

    def _mavlink_channel(self, sysid: int, direction: str, dialect: str) -> int:
        topic = S.mavlink_topic(sysid, direction)
        if topic not in self._channels:
            meta = {"sysid": str(int(sysid)), "dialect": dialect, "direction": direction, "mavlink_version": "2",
                    "schema_version": str(S.LOG_SCHEMA_VERSION),
                    "timestamps": "log_time = receive time (from_vehicle) or send time (to_vehicle), ns since epoch"}
            self._channels[topic] = self._w.add_channel(topic, S.MAVLINK_ENCODING, 0, meta)
        return self._channels[topic]

    # -- world ---------------------------------------------------------------------------------------------
    def log_world(self, world: World, cfg: ScenarioConfig | None = None, sim_time_s: float | None = None,
                  obs: np.ndarray | None = None, actions: np.ndarray | None = None,
                  rewards: np.ndarray | None = None, index: int | None = None,
                  wall_time_ns: int | None = None, *, observe_in_writer: bool = False) -> list[Event]:
        """Log one step of world row `index` (default: the run's world_index); returns the events it saw.

        obs [B, A, F] or [A, F]; actions [B, A, 2] or [A, 2] (accel m/s^2, heading rate rad/s); rewards [B, A] or [A].
        sim_time_s is the run's sim clock (monotonic across episodes); it defaults to (calls so far) * cfg.dt_s.
        observe_in_writer=True (in place of obs): the writer process computes `sim.observe.observe` of the logged
        frame (the same float32 values the caller would get from the same world), in batches of frames, so the
        control loop (the bridge's) does not pay for it."""
        cfg = cfg or self._cfg
        if cfg is None:
            raise ValueError("log_world needs a ScenarioConfig (pass cfg here or to RunLog.open)")
        if observe_in_writer and obs is not None:
            raise ValueError("log_world: pass obs or observe_in_writer=True, not both")
        self._cfg = cfg
        i = self.world_index if index is None else int(index)
        t_ns = time.time_ns() if wall_time_ns is None else int(wall_time_ns)
        if sim_time_s is None:
            sim_time_s = self._n_world_frames * cfg.dt_s
        self._n_world_frames += 1
        fields = frame_fields(world, i, sim_time_s)
        prev, self._prev_fields = self._prev_fields, fields
        frame = None
        if may_have_events(prev, fields):  # else events_between would find none: skip building the frames
            frame = WorldFrame.from_fields(fields)
            events = events_between(None if prev is None else WorldFrame.from_fields(prev), frame)
        else:
            events = []
        if cfg is not self._sent_cfg:
            self._w.add_config(cfg)
            self._sent_cfg = cfg
        o, a, r = _row(obs, i, 3), _row(actions, i, 3), _row(rewards, i, 2)
        self._w.write_world(self._channels[S.T_WORLD_STATE],
                            pack_step(fields, t_ns, events, (cfg.width_m, cfg.height_m), o, a, r, observe_in_writer))
        if self._rerun is not None:
            self._rerun.log_frame(frame or WorldFrame.from_fields(fields), cfg, wall_time_s=t_ns * 1e-9,
                                  events=events, rewards=None if r is None else r.tolist())
        return events

    def log_metadata(self, name: str, record: dict[str, str]) -> None:
        """An extra MCAP metadata record (flat strings), e.g. `swarm.bridge`; never dropped."""
        self._w.add_metadata(name, record)

    # -- MAVLink and the link ----------------------------------------------------------------------------
    def log_mavlink(self, raw: bytes, direction: str, sysid: int, t_ns: int | None = None,
                    dialect: str = "ardupilotmega") -> bool:
        """One raw MAVLink frame exactly as on the wire; t_ns is its receive (or send) time, default now. The
        message's sequence is the frame's seq byte (set by the writer)."""
        ch = self._mavlink.get((sysid, direction))
        if ch is None:
            ch = self._mavlink[(sysid, direction)] = self._mavlink_channel(sysid, direction, dialect)
        if type(raw) is not bytes:
            raw = bytes(raw)
        return self._write_frame(ch, time.time_ns() if t_ns is None else t_ns, raw)

    def log_mavlink_frames(self, frames: list, direction: str, t_ns: int | None = None, sysid: int | None = None,
                           dialect: str = "ardupilotmega") -> bool:
        """The raw frames of one read (or one send), exactly as on the wire, in order, all with receive (or send)
        time t_ns (default now): one call and one queue entry for the lot, one message a frame in the file (as
        `log_mavlink` of each). sysid None: each frame's channel is its own header's system id. The frames (bytes
        or bytearray) must not change later."""
        if t_ns is None:
            t_ns = time.time_ns()
        if sysid is None:
            ids = {f[5] if f[0] == 0xFD else f[3] for f in frames}
            if len(ids) > 1:                         # frames of several systems in one read: one by one, in order
                for f in frames:
                    self.log_mavlink(f, direction, f[5] if f[0] == 0xFD else f[3], t_ns, dialect)
                return True
            if not ids:
                return True
            sysid = ids.pop()
        ch = self._mavlink.get((sysid, direction))
        if ch is None:
            ch = self._mavlink[(sysid, direction)] = self._mavlink_channel(sysid, direction, dialect)
        return self._w.write_frames(ch, t_ns, frames)

    def log_telemetry(self, sysid: int, msg_type: str, fields: dict, time_s: float, t_ns: int | None = None) -> bool:
        """A decoded MAVLink message from vehicle `sysid` (fields as pymavlink's to_dict(), units as MAVLink's)."""
        ch = self._telemetry.get(sysid)
        if ch is None:
            ch = self._telemetry[sysid] = self._json_channel(S.telemetry_topic(sysid), "swarm.Telemetry",
                                                             {"sysid": str(int(sysid))})
        body = {"sysid": int(sysid), "time_s": float(time_s), "msg_type": msg_type, "fields": fields}
        return self._w.write_encoded(ch, time.time_ns() if t_ns is None else t_ns, "json", body)

    def log_setpoint(self, sysid: int, kind: str, fields: dict[str, float], time_s: float,
                     t_ns: int | None = None) -> bool:
        return self.log_setpoint_values(sysid, kind, tuple(fields), tuple(fields.values()), time_s, t_ns)

    def log_setpoint_values(self, sysid: int, kind: str, names: tuple[str, ...], values: tuple[float, ...],
                            time_s: float, t_ns: int | None = None) -> bool:
        """`log_setpoint` with the fields as names and values (plain tuples: the writer builds the JSON; the
        same message). Pass the same `names` tuple for every setpoint of a kind."""
        return self._w.write_encoded(self._channels[S.T_SETPOINTS], time.time_ns() if t_ns is None else t_ns,
                                     "setpoint", (sysid, time_s, kind, names, values))

    def log_link_event(self, sysid: int, kind: str, detail: str = "", time_s: float = 0.0,
                       t_ns: int | None = None) -> bool:
        """kind: connected | lost | recovered | mode_change | failsafe | armed | disarmed | other."""
        if kind not in S.LINK_EVENT_KINDS:
            raise ValueError(f"link event kind {kind!r}: expected one of {', '.join(S.LINK_EVENT_KINDS)}")
        t_ns = time.time_ns() if t_ns is None else t_ns
        body = {"sysid": int(sysid), "time_s": float(time_s), "kind": kind, "detail": detail}
        self._w.write_encoded(self._channels[S.T_LINK_EVENTS], t_ns, "json", body)
        level = "warning" if kind in ("lost", "failsafe") else "info"
        return self.log_text(f"vehicle {sysid}: {kind} {detail}".strip(), level, name="link", t_ns=t_ns)

    def log_text(self, text: str, level: str = "info", name: str = "swarm", t_ns: int | None = None) -> bool:
        t_ns = time.time_ns() if t_ns is None else t_ns
        if level not in fox.LOG_LEVEL:
            raise ValueError(f"log level {level!r}: expected one of {', '.join(fox.LOG_LEVEL)}")
        return self._w.write_encoded(self._channels[S.T_LOG], t_ns, "log", (str(text), t_ns, level, str(name)))

    # -- training and evaluation ----------------------------------------------------------------------
    def log_metrics(self, metrics: dict) -> bool:
        """One generation: generation (int), fitness [individuals], elite (index), success_rate, losses {name:
        value}, scalars {name: value}; any other numeric key goes into scalars."""
        known = {"generation", "wall_time_s", "fitness", "elite", "success_rate", "losses", "scalars"}
        body = {"generation": int(metrics["generation"]),
                "wall_time_s": float(metrics.get("wall_time_s", time.time() - self._t0_wall_s)),
                "fitness": [float(f) for f in metrics.get("fitness", [])],
                "elite": None if metrics.get("elite") is None else int(metrics["elite"]),
                "success_rate": None if metrics.get("success_rate") is None else float(metrics["success_rate"]),
                "losses": {k: float(v) for k, v in metrics.get("losses", {}).items()},
                "scalars": {**{k: float(v) for k, v in metrics.get("scalars", {}).items()},
                            **{k: float(v) for k, v in metrics.items() if k not in known}}}
        if self._rerun is not None:
            self._rerun.log_metrics(body)
        elif self._rerun_in_writer:
            self._w.add_rerun_metrics(body, time.time())
        return self._w.write_encoded(self._channels[S.T_TRAIN_METRICS], time.time_ns(), "json", body)

    def log_eval(self, name: str, rows: list[dict]) -> bool:
        """An evaluation table: one dict per row (e.g. one per scenario or per policy)."""
        columns = list(dict.fromkeys(k for row in rows for k in row))
        return self._w.write_encoded(self._channels[S.T_EVAL], time.time_ns(), "json",
                                     {"name": name, "columns": columns, "rows": rows})

    # -- lifecycle ------------------------------------------------------------------------------------------
    def stats(self) -> dict:
        return self._w.stats()

    def close(self, status: str = "completed") -> dict:
        """Drain, write the run-end record and the footer; returns the writer's counters."""
        end = {"status": status, "ended_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
               "wall_time_s": f"{time.time() - self._t0_wall_s:.3f}"}
        return self._w.close(end)

    def __enter__(self) -> "RunLog":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close("completed" if exc_type is None else f"failed: {exc_type.__name__}")

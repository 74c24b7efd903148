"""Serialisation of a run log's messages, run where the file is written (the writer process), not in the caller.

The caller enqueues plain data: ready bytes, a JSON body, a log line's fields, or one world step as a
`WorldFrame` with its events and the step's observation/action/reward rows (numpy, copied once). `McapSink`
turns them into MCAP records: JSON (compact; orjson where it writes the same values, see `encode_json`),
Foxglove protobuf (the per-step messages packed by `logs.foxglove_wire`), and the world step's several messages.

The `/world/scene` channel carries the static geometry (entity `battlefield`: the outline, the PA and the NFZs)
only when it changes (the first step, a new episode, a moved or removed zone); every step carries the agents'
entities (`uav_<i>`), and an agent that is no longer present is deleted. Foxglove SceneUpdate entities persist
until replaced or deleted (lifetime 0), so the picture at any step is the same as when every step carried all.
"""

from __future__ import annotations

import json

import numpy as np

try:
    import orjson
except ImportError:                      # the standard library alone writes the same values, slower
    orjson = None

from logs import foxglove_msgs as fox
from logs import foxglove_wire as wire
from logs import schemas as S
from logs.frame import WorldFrame
from sim.observe import observe

_ENCODE = json.JSONEncoder(separators=(",", ":"), check_circular=False).encode


def encode_json(body) -> bytes:
    """Compact JSON of `body`. orjson writes it where that gives the same values as the standard library (about
    ten times faster on the float arrays of a world step): floats in the shortest text that reads back to the same
    float64, as `repr` does (`1e-5` where `json` writes `1e-05`), strings in UTF-8. Where orjson would write
    other values, the standard library encodes it, as before: a non-finite float (orjson writes `null` for NaN,
    `json` writes `NaN`), a float subclass, a non-string key, an integer beyond 64 bits. Output containing
    `null` at all goes that way too, which keeps the check one byte search."""
    if orjson is not None:
        try:
            data = orjson.dumps(body)
        except TypeError:
            pass
        else:
            if b"null" not in data:
                return data
    return _ENCODE(body).encode()


def encode_log(payload: tuple) -> bytes:
    """payload: (text, time_ns, level, name) -> foxglove.Log bytes."""
    text, t_ns, level, name = payload
    return fox.log_line(text, t_ns, level, name).SerializeToString()


CODECS = {"json": encode_json, "log": encode_log}


OBSERVE_BATCH = 32     # frames whose observations are computed together (sim.observe is vectorised over worlds)


def _static_key(frame: WorldFrame) -> tuple:
    live = frame.nfz_present
    return (frame.pa_center_m.tobytes(), frame.pa_radius_m, frame.nfz_center_m[live].tobytes(),
            frame.nfz_radius_m[live].tobytes())


class WorldExpander:
    """One world step -> its messages (state, scene, poses, transforms, events, log lines, obs, actions, rewards).

    Keeps what the scene last carried, so the static entity is written only when it changes."""

    def __init__(self, channel_of):
        self._ch = channel_of            # topic -> channel id
        self._static: tuple | None = None
        self._present: bytes | None = None   # the last frame's `present` flags
        self.cfg = None                  # the run's ScenarioConfig (a `config` item), for obs computed here
        self._pending: list[tuple] = []  # (frame, t_ns, stamp) whose observations are computed here, in a batch

    def expand(self, item: tuple) -> list[tuple]:
        _, frame, t_ns, events, size_m, obs, actions, rewards, observe_here = item
        ch = self._ch
        step = frame.step
        out = [(ch(S.T_WORLD_STATE), t_ns, t_ns, step, encode_json(frame.to_json()))]
        key = _static_key(frame)
        static = key != self._static or any(ev.kind == "episode_start" for ev in events)
        self._static = key
        present = frame.present.tobytes()
        gone = [] if self._present is None or present == self._present else \
            np.flatnonzero(np.frombuffer(self._present, bool) & ~frame.present).tolist()
        self._present = present
        scene, poses, transforms = wire.step_messages(frame, t_ns, size_m[0], size_m[1], static=static, deleted=gone)
        out.append((ch(S.T_SCENE), t_ns, t_ns, step, scene))
        out.append((ch(S.T_POSES), t_ns, t_ns, step, poses))
        out.append((ch(S.T_TRANSFORMS), t_ns, t_ns, step, transforms))
        for ev in events:
            text = ev.text()
            body = {"sim_time_s": ev.sim_time_s, "step": step, "world_index": frame.world_index,
                    "kind": ev.kind, "agent": ev.agent, "where_m": list(ev.where_m), "text": text}
            out.append((ch(S.T_WORLD_EVENTS), t_ns, t_ns, step, encode_json(body)))
            level = "warning" if ev.kind in ("lost", "breached") else "info"
            out.append((ch(S.T_LOG), t_ns, t_ns, 0, encode_log((text, t_ns, level, "world"))))
        stamp = {"sim_time_s": frame.sim_time_s, "step": step, "world_index": frame.world_index}
        if observe_here:                 # log_world(observe_in_writer=True): this frame's observations, computed here
            if self._pending and self._pending[0][0].pos_m.shape != frame.pos_m.shape or \
                    self._pending and self._pending[0][0].nfz_radius_m.shape != frame.nfz_radius_m.shape:
                out += self.flush_observations()
            self._pending.append((frame, t_ns, stamp))
            if len(self._pending) >= OBSERVE_BATCH:
                out += self.flush_observations()
        elif obs is not None:
            out.append((ch(S.T_OBSERVATIONS), t_ns, t_ns, 0, encode_json({**stamp, "obs": obs.tolist()})))
        if actions is not None:
            out.append((ch(S.T_ACTIONS), t_ns, t_ns, 0, encode_json(
                {**stamp, "accel_m_s2": actions[:, 0].tolist(), "heading_rate_rad_s": actions[:, 1].tolist()})))
        if rewards is not None:
            out.append((ch(S.T_REWARDS), t_ns, t_ns, 0, encode_json({**stamp, "reward": rewards.tolist()})))
        return out

    def flush_observations(self) -> list[tuple]:
        """The `/rl/observations` messages of the frames waiting for theirs: one `sim.observe.observe` call over
        all of them as one batch of worlds (rows are independent, so each row equals observe of its own world)."""
        if not self._pending:
            return []
        frames = [p[0] for p in self._pending]
        obs = observe(WorldFrame.stack(frames), self.cfg)
        ch = self._ch(S.T_OBSERVATIONS)
        out = [(ch, t_ns, t_ns, 0, encode_json({**stamp, "obs": row.tolist()}))
               for (_, t_ns, stamp), row in zip(self._pending, obs)]
        self._pending = []
        return out

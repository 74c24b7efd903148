"""Replay a run log into a Rerun sink: the same picture the live run drew, from the MCAP alone.

World frames come from `/world/state` (exact float64 arrays), the scenario from the `swarm.run` metadata, rewards
from `/rl/rewards` (sent in bulk, by columns), training curves from `/train/metrics`, text from `/log`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
import rerun as rr

from logs import schemas as S
from logs.errors import LogError
from logs.frame import WorldFrame, events_between
from logs.reader import RunLogFile
from logs.rerun_sink import RerunSink
from sim.config import ConfigError, ScenarioConfig


@dataclass
class ReplaySummary:
    frames: int = 0
    episodes: int = 0
    reward_steps: int = 0
    generations: int = 0
    log_lines: int = 0
    events: dict[str, int] = field(default_factory=dict)


def scenario_of(run: RunLogFile) -> ScenarioConfig:
    """The run's scenario from its metadata (the defaults when the run logged none, e.g. a bench)."""
    text = run.metadata.get("scenario_config", "")
    try:
        data = json.loads(text) if text else {}
        return ScenarioConfig.from_dict(data, where=f"{run.path} scenario_config") if data else ScenarioConfig()
    except (json.JSONDecodeError, ConfigError) as err:
        raise LogError(f"{run.path}: unreadable scenario_config metadata ({err})") from None


def replay(run: RunLogFile, sink: RerunSink) -> ReplaySummary:
    cfg = scenario_of(run)
    sink.style_world(cfg)
    summary = ReplaySummary()
    reward_t, reward_rows = [], []
    prev: WorldFrame | None = None
    topics = {S.T_WORLD_STATE, S.T_REWARDS, S.T_TRAIN_METRICS, S.T_LOG}
    for msg in run.messages(topics):
        body = msg.decoded
        if msg.topic == S.T_WORLD_STATE:
            frame = WorldFrame.from_json(body)
            events = events_between(prev, frame)
            prev = frame
            sink.log_frame(frame, cfg, wall_time_s=msg.log_time_ns * 1e-9, events=events)
            summary.frames += 1
            for e in events:
                summary.events[e.kind] = summary.events.get(e.kind, 0) + 1
        elif msg.topic == S.T_REWARDS:
            reward_t.append(body["sim_time_s"])
            reward_rows.append(body["reward"])
        elif msg.topic == S.T_TRAIN_METRICS:
            sink.log_metrics(body, wall_time_s=msg.log_time_ns * 1e-9)
            summary.generations += 1
        elif msg.topic == S.T_LOG:
            summary.log_lines += 1
    summary.episodes = summary.events.get("episode_start", 0)
    summary.reward_steps = len(reward_rows)
    if reward_rows:
        _send_rewards(sink.rec, np.asarray(reward_t), reward_rows)
    return summary


def _send_rewards(rec: rr.RecordingStream, t_s: np.ndarray, rows: list[list[float]]) -> None:
    """Reward curves of every agent in one call per agent (columns, not one log call per step)."""
    width = max(len(r) for r in rows)
    table = np.full((len(rows), width), np.nan)
    for k, r in enumerate(rows):
        table[k, :len(r)] = r
    for a in range(width):
        name = "evader_0" if a == width - 1 else f"pursuer_{a}"
        keep = np.isfinite(table[:, a])
        if keep.any():
            rec.send_columns(f"charts/reward/{name}", indexes=[rr.TimeColumn("sim_time", duration=t_s[keep])],
                             columns=rr.Scalars.columns(scalars=table[keep, a]))

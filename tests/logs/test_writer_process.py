"""The writer process: what it computes (observations, the scene) matches the caller's view of the world, the
three ways of writing give the same file contents, a stalled writer costs drops and never a blocked caller, and
the forked writer holds none of the run's descriptors."""

import os
import signal
import socket
import time

import numpy as np
import pytest
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

import logs.writer as W
from logs import foxglove_msgs as fox
from logs import schemas as S
from logs.frame import WorldFrame
from logs.reader import open_run
from logs.runlog import RunLog
from sim.config import ScenarioConfig
from sim.observe import observe
from sim.scenario import sample_worlds
from sim.step import step
from tests.logs.runs import chase, mavlink_frames


def _episode(cfg, seed=5, steps=70, batch=2):
    world = sample_worlds(cfg, np.random.default_rng(seed), batch)
    out = []
    for _ in range(steps):
        out.append(world)
        world, _ = step(world, chase(world, cfg), cfg)
    return out


def test_observations_computed_by_the_writer_equal_the_callers(tmp_path):
    cfg = ScenarioConfig()
    worlds = _episode(cfg, steps=70)                  # more than two batches of OBSERVE_BATCH frames
    path = tmp_path / "obs.mcap"
    log = RunLog.open(path, {"command": "test"}, cfg=cfg, world_index=1)
    for k, w in enumerate(worlds):
        log.log_world(w, cfg, sim_time_s=k * cfg.dt_s, wall_time_ns=1_000 + k, observe_in_writer=True)
    log.close()
    got = [m.decoded for m in open_run(path).messages({S.T_OBSERVATIONS})]
    assert [b["step"] for b in got] == [int(w.step[1]) for w in worlds]
    for body, w in zip(got, worlds):
        expected = observe(w, cfg)[1]
        assert np.array_equal(np.asarray(body["obs"], np.float32), expected)
        assert body["world_index"] == 1


def _scene_run(tmp_path, cfg):
    """An episode in which the PA moves at step 10 and pursuer 1 leaves at step 15, then a new episode."""
    worlds = _episode(cfg, steps=20, batch=1)
    worlds[10] = worlds[10].replace(pa_center_m=worlds[10].pa_center_m + 25.0)
    for k in range(11, 20):
        worlds[k] = worlds[k].replace(pa_center_m=worlds[10].pa_center_m)
    for k in range(15, 20):
        present = worlds[k].present.copy()
        present[0, 1] = False
        worlds[k] = worlds[k].replace(present=present)
    worlds += _episode(cfg, seed=9, steps=5, batch=1)
    path = tmp_path / "scene.mcap"
    log = RunLog.open(path, {"command": "test"}, cfg=cfg)
    frames = []
    for k, w in enumerate(worlds):
        log.log_world(w, cfg, sim_time_s=k * cfg.dt_s, wall_time_ns=10_000 + k)
        frames.append(WorldFrame.from_world(w, 0, k * cfg.dt_s))
    log.close()
    return path, frames


def _entities(update: SceneUpdate) -> dict[str, bytes]:
    """Entities by id, without their timestamps."""
    out = {}
    for e in update.entities:
        e = type(e).FromString(e.SerializeToString())
        e.ClearField("timestamp")
        out[e.id] = e.SerializeToString()
    return out


def test_scene_carries_the_static_entity_only_when_it_changes_and_adds_up_to_the_full_picture(tmp_path):
    cfg = ScenarioConfig()
    path, frames = _scene_run(tmp_path, cfg)
    updates = [m.decoded for m in open_run(path).messages({S.T_SCENE})]
    assert len(updates) == len(frames)
    with_static = [k for k, u in enumerate(updates) if any(e.id == "battlefield" for e in u.entities)]
    assert with_static == [0, 10, 20], with_static        # first step, the PA moved, the new episode
    deleted = [(k, d.id) for k, u in enumerate(updates) for d in u.deletions]
    left = [(k, f"uav_{a}") for k in range(1, len(frames))
            for a in np.flatnonzero(frames[k - 1].present & ~frames[k].present).tolist()]
    assert (15, "uav_1") in deleted and deleted == left
    # Applying the updates in order gives, at every step, the scene that a full update would have drawn.
    shown: dict[str, bytes] = {}
    for k, (u, frame) in enumerate(zip(updates, frames)):
        for d in u.deletions:
            shown.pop(d.id, None)
        shown.update(_entities(u))
        full = _entities(fox.scene_update(frame, 0, cfg.width_m, cfg.height_m, static=True))
        assert shown == full, f"step {k}"


def test_observations_are_given_or_computed_by_the_writer_not_both(tmp_path):
    cfg = ScenarioConfig()
    w = _episode(cfg, steps=1)[0]
    log = RunLog.open(tmp_path / "both.mcap", {"command": "test"}, cfg=cfg)
    with pytest.raises(ValueError, match="not both"):
        log.log_world(w, cfg, obs=observe(w, cfg), observe_in_writer=True)
    log.close()


def _deterministic_run(path, process=True):
    cfg = ScenarioConfig()
    log = RunLog.open(path, {"command": "test"}, cfg=cfg, process=process)
    for k, w in enumerate(_episode(cfg, steps=40)):
        t = 1_000_000 + 1000 * k
        log.log_world(w, cfg, sim_time_s=k * cfg.dt_s, obs=None if k % 2 else observe(w, cfg),
                      observe_in_writer=bool(k % 2),
                      actions=chase(w, cfg), rewards=np.full(w.pos_m.shape[:2], 0.5), wall_time_ns=t)
        up, down = mavlink_frames(2, k)
        log.log_mavlink(up, "from_vehicle", 2, t_ns=t + 1)
        log.log_mavlink(bytearray(down), "to_vehicle", 2, t_ns=t + 2)
        log.log_telemetry(2, "HEARTBEAT", {"type": 1}, time_s=k * 0.1, t_ns=t + 3)
        log.log_setpoint(2, "SET_POSITION_TARGET_LOCAL_NED", {"vn_m_s": 1.5}, time_s=k * 0.1, t_ns=t + 4)
        if k == 7:
            log.log_link_event(2, "lost", "no HEARTBEAT", time_s=0.7, t_ns=t + 5)
    log.close()
    run = open_run(path)
    return sorted((m.topic, m.log_time_ns, m.sequence, m.data) for m in run.messages())


def test_forked_exec_and_thread_writers_write_the_same_messages(tmp_path, monkeypatch):
    forked = _deterministic_run(tmp_path / "fork.mcap")
    threaded = _deterministic_run(tmp_path / "thread.mcap", process=False)
    monkeypatch.setattr(W, "START", "exec")
    execd = _deterministic_run(tmp_path / "exec.mcap")
    assert len(forked) > 300
    assert forked == threaded == execd


def _frames_run(path, batched: bool):
    """Reads of MAVLink 2 frames of vehicle 2 (one read with vehicle 3's and a MAVLink 1 frame in it), sends to
    vehicle 2, and setpoints; logged one frame a call, or one call a read."""
    log = RunLog.open(path, {"command": "test"})
    v1 = bytearray(mavlink_frames(3, 9)[0])
    v1[0] = 0xFE                                  # a MAVLink 1 header: system id at byte 3
    v1[3] = 3
    for k in range(30):
        t = 1_000 + 10 * k
        read = [bytearray(mavlink_frames(2, k + j)[0]) for j in range(k % 4 + 1)]
        if k == 7:
            read[1:1] = [mavlink_frames(3, k)[0], bytes(v1)]
        down = mavlink_frames(2, k)[1]
        if batched:
            log.log_mavlink_frames(read, "from_vehicle", t_ns=t)
            log.log_mavlink_frames([down], "to_vehicle", t_ns=t + 1, sysid=2)
            log.log_setpoint_values(2, "SET_POSITION_TARGET_LOCAL_NED", ("vn_m_s", "type_mask"), (1.5 + k, 0x9C7),
                                    time_s=k * 0.1, t_ns=t + 2)
        else:
            for f in read:
                log.log_mavlink(f, "from_vehicle", f[5] if f[0] == 0xFD else f[3], t_ns=t)
            log.log_mavlink(down, "to_vehicle", 2, t_ns=t + 1)
            log.log_setpoint(2, "SET_POSITION_TARGET_LOCAL_NED", {"vn_m_s": 1.5 + k, "type_mask": 0x9C7},
                             time_s=k * 0.1, t_ns=t + 2)
    stats = log.close()
    return [(m.topic, m.log_time_ns, m.sequence, m.data) for m in open_run(path).messages()], stats


def test_one_call_a_read_writes_what_one_call_a_frame_writes(tmp_path):
    batched, stats = _frames_run(tmp_path / "batched.mcap", batched=True)
    single, _ = _frames_run(tmp_path / "single.mcap", batched=False)
    assert batched == single
    assert stats["enqueued"] == stats["written"] == len(single) == 30 + sum(k % 4 + 1 for k in range(30)) + 2 + 30
    assert {t for t, *_ in single} == {"/mavlink/2/from_vehicle", "/mavlink/3/from_vehicle", "/mavlink/2/to_vehicle",
                                       S.T_SETPOINTS}


def test_a_dropped_read_counts_every_frame(tmp_path):
    log = RunLog.open(tmp_path / "full.mcap", {"command": "test"}, queue_max=0)
    assert not log.log_mavlink_frames([mavlink_frames(2, k)[0] for k in range(3)], "from_vehicle", t_ns=1)
    stats = log.close()
    assert stats["dropped"] == 3 and stats["dropped_by_topic"] == {"/mavlink/2/from_vehicle": 3}


def test_a_stalled_writer_costs_drops_not_a_blocked_caller(tmp_path):
    log = RunLog.open(tmp_path / "stalled.mcap", {"command": "test"}, queue_max=5000)
    pid = log._w._pid
    up, _ = mavlink_frames(3, 1)
    os.kill(pid, signal.SIGSTOP)                       # a writer that cannot keep up (a stuck disk)
    try:
        worst = 0.0
        for k in range(120_000):                      # ~5 MB of frames: more than the pipe and the queue hold
            t0 = time.perf_counter()
            log.log_mavlink(up, "from_vehicle", 3, t_ns=k)
            worst = max(worst, time.perf_counter() - t0)
        stats = log.stats()
    finally:
        os.kill(pid, signal.SIGCONT)
    assert stats["dropped"] > 0 and stats["dropped_by_topic"] == {"/mavlink/3/from_vehicle": stats["dropped"]}
    assert stats["enqueued"] + stats["dropped"] == 120_000
    assert worst < 0.05, f"one call took {worst * 1e3:.1f} ms"
    final = log.close()
    run = open_run(tmp_path / "stalled.mcap")
    assert not run.cut_short
    assert run.end["dropped"] == str(final["dropped"]) == str(stats["dropped"])
    assert run.message_counts["/mavlink/3/from_vehicle"] == final["enqueued"] == final["written"]


@pytest.mark.skipif(not os.path.isdir("/proc/self/fd"), reason="needs /proc")
def test_the_forked_writer_holds_none_of_the_runs_descriptors(tmp_path):
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    inode = os.fstat(server.fileno()).st_ino
    try:
        log = RunLog.open(tmp_path / "fds.mcap", {"command": "test"})
        pid = log._w._pid

        def held():
            out = []
            for fd in os.listdir(f"/proc/{pid}/fd"):
                try:
                    out.append(os.readlink(f"/proc/{pid}/fd/{fd}"))
                except OSError:
                    pass
            return out

        deadline = time.monotonic() + 10               # the child closes what it inherited as it starts
        while f"socket:[{inode}]" in held() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert f"socket:[{inode}]" not in held()
        assert any(h.endswith("fds.mcap") for h in held())
        time.sleep(0.2)
        assert f"socket:[{inode}]" not in held()
        log.close()
    finally:
        server.close()

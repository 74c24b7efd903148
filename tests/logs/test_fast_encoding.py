"""The log's fast paths write what the libraries write: Foxglove bytes as protobuf, JSON values as json, MCAP records
as mcap; world steps travel to the writer process as plain data and come back the same."""

import math

import numpy as np
import pytest

from logs import foxglove_msgs as fox
from logs import foxglove_wire as wire
from logs.frame import WorldFrame


def _frame(rng, A=7, K=6, special=None) -> WorldFrame:
    pos = rng.uniform(-50, 550, (A, 2))
    heading = rng.uniform(-math.pi, math.pi, A)
    if special is not None:              # zeros, negative zeros, non-finite values in every slot they can take
        pos.flat[rng.integers(0, 2 * A, 3)] = special
        if not math.isinf(special):      # math.sin(inf) raises in both encoders
            heading[rng.integers(0, A, 2)] = special
    return WorldFrame(sim_time_s=1.5, step=3, world_index=0, pos_m=pos, speed_m_s=np.full(A, 2.0),
                      heading_rad=heading, alive=rng.random(A) < 0.7, present=rng.random(A) < 0.8,
                      slot=np.arange(A), n_slots=A - 1, pa_center_m=np.array([250.0, 250.0]), pa_radius_m=30.0,
                      nfz_center_m=rng.uniform(0, 500, (K, 2)), nfz_radius_m=np.full(K, 20.0),
                      nfz_present=rng.random(K) < 0.7, outcome=0)


@pytest.mark.parametrize("special", [None, 0.0, -0.0, float("nan"), float("inf"), 2 * math.pi])
def test_same_bytes_as_the_protobuf_library(special):
    rng = np.random.default_rng(0)
    for k in range(50):
        frame = _frame(rng, special=special)
        t_ns = int(rng.integers(0, 2**62)) if k else 0           # 0: a timestamp with no fields at all
        if k == 1:
            t_ns = 3 * 1_000_000_000                            # whole seconds: nanos left out
        for static, deleted in ((False, []), (True, []), (False, [1, 4]), (True, [0])):
            got = wire.scene_update(frame, t_ns, 500.0, 400.0, static=static, deleted=deleted)
            want = fox.scene_update(frame, t_ns, 500.0, 400.0, static=static, deleted=deleted)
            assert got == want.SerializeToString()
        assert wire.poses_in_frame(frame, t_ns) == fox.poses_in_frame(frame, t_ns).SerializeToString()
        assert wire.frame_transforms(frame, t_ns) == fox.frame_transforms(frame, t_ns).SerializeToString()
        assert wire.step_messages(frame, t_ns, 500.0, 400.0, static=k % 2 == 0, deleted=[2] if k % 3 else []) == (
            wire.scene_update(frame, t_ns, 500.0, 400.0, static=k % 2 == 0, deleted=[2] if k % 3 else []),
            wire.poses_in_frame(frame, t_ns), wire.frame_transforms(frame, t_ns))


def test_decodes_to_the_library_message():
    frame = _frame(np.random.default_rng(1))
    msg = fox.SceneUpdate.FromString(wire.scene_update(frame, 123, 500.0, 500.0, static=True))
    assert msg == fox.scene_update(frame, 123, 500.0, 500.0, static=True)
    assert [e.id for e in msg.entities] == ["battlefield"] + [f"uav_{a}" for a in np.flatnonzero(frame.present)]


def test_json_fast_path_reads_back_the_same_values():
    """encode_json (orjson where it writes the same values) against the standard library, float64 bit for bit."""
    import json
    import struct

    from logs.encode import encode_json

    rng = np.random.default_rng(2)
    floats = [struct.unpack("<d", struct.pack("<Q", int(b)))[0] for b in rng.integers(0, 2**63, 2000)]
    floats = [f for f in floats if math.isfinite(f)] + [0.0, -0.0, 1e-5, 1e16, 5e-324, 1.7976931348623157e308]
    floats += rng.normal(0, 100, 500).astype(np.float32).tolist()
    body = {"pos_m": [floats[i:i + 2] for i in range(0, len(floats) - 1, 2)], "step": 3, "ok": True,
            "text": "capture at (1.0, 2.0) m \u00e9", "n": 2**60}
    got = json.loads(encode_json(body))
    assert got == body
    assert [struct.pack("<d", x) for pair in got["pos_m"] for x in pair] == \
        [struct.pack("<d", x) for pair in body["pos_m"] for x in pair]
    # what orjson would write differently goes through the standard library: the same text as before
    for odd in ({"x": float("nan")}, {"x": None}, {1: 2.0}, {"x": 2**70}, {"x": np.float64(1.5)},
                {"x": float("inf")}):
        assert encode_json(odd) == json.dumps(odd, separators=(",", ":")).encode()


def test_message_index_record_as_the_mcap_library_writes_it():
    from mcap.data_stream import RecordBuilder
    from mcap.records import MessageIndex

    from logs.writer_proc import _FastIndex

    rng = np.random.default_rng(3)
    for n in (0, 1, 7, 3000):
        records = [(int(t), int(o)) for t, o in zip(rng.integers(0, 2**63, n), rng.integers(0, 2**40, n))]
        want, got = RecordBuilder(), RecordBuilder()
        MessageIndex(5, records).write(want)
        _FastIndex(5, records).write(got)
        assert got.end() == want.end()


def test_fast_writer_writes_the_mcap_library_file():
    """_FastWriter (packed message records, fast message index, its own chunk closing) at mcap's zstd level 3 writes
    the same bytes as mcap's Writer; at the level the log uses the same messages read back."""
    import io

    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    from logs.writer_proc import ZSTD_LEVEL, _FastWriter

    rng = np.random.default_rng(4)
    messages = [(int(rng.integers(1, 4)), 10**18 + int(t), rng.bytes(int(rng.integers(0, 300))), int(s))
                for t, s in zip(np.sort(rng.integers(0, 10**9, 20_000)), rng.integers(0, 256, 20_000))]

    def write(cls, **kw) -> bytes:
        out = io.BytesIO()
        w = cls(out, chunk_size=64 * 1024, compression=CompressionType.ZSTD, **kw)
        w.start(profile="swarm", library="test")
        for c in (1, 2, 3):
            w.register_channel(f"/t{c}", "raw", 0)
        for k, (channel, t, data, seq) in enumerate(messages):
            w.add_message(channel, t, data, t, seq)
            if k % 7000 == 0:
                w.flush()
        w.finish()
        return out.getvalue()

    fast = write(_FastWriter, zstd_level=3)
    assert fast == write(Writer)
    packed = write(_FastWriter, zstd_level=ZSTD_LEVEL)
    read = [(c.id, m.log_time, m.data, m.sequence) for _, c, m in
            make_reader(io.BytesIO(packed)).iter_messages(log_time_order=False)]
    assert read == [(c, t, d, s) for c, t, d, s in messages]


def test_stacked_frames_are_the_concatenated_worlds():
    import dataclasses

    from sim.world import World

    rng = np.random.default_rng(6)
    frames = [_frame(rng) for _ in range(5)]
    got, want = WorldFrame.stack(frames), World.concat([f.to_world() for f in frames])
    for f in dataclasses.fields(World):
        a, b = getattr(got, f.name), getattr(want, f.name)
        assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b), f.name


def test_a_packed_world_step_unpacks_to_the_same_step():
    import pickle

    from logs.frame import Event, pack_step, unpack_step

    rng = np.random.default_rng(7)
    frame = _frame(rng)
    events = [Event("lost", 2, (1.5, -2.0), 3.25), Event("episode_start", -1, (250.0, 250.0), 0.0)]
    actions, rewards = rng.normal(size=(7, 2)), rng.normal(size=7).astype(np.float32)
    for obs, here in ((None, True), (rng.normal(size=(7, 16)).astype(np.float32), False), (None, False)):
        item = pack_step(frame.fields(), 12345, events, (500.0, 400.0), obs, actions, rewards, here)
        item = pickle.loads(pickle.dumps(item))
        kind, f, t_ns, evs, size_m, o, a, r, observe_in_writer = unpack_step(item)
        assert (kind, t_ns, evs, size_m, observe_in_writer) == ("world", 12345, events, (500.0, 400.0), here)
        assert f.to_json() == frame.to_json() and f.outcome == frame.outcome
        assert a.dtype == actions.dtype and np.array_equal(a, actions) and np.array_equal(r, rewards)
        assert r.dtype == np.float32
        assert o == obs if not isinstance(obs, np.ndarray) else (o.dtype == obs.dtype and np.array_equal(o, obs))


def test_raw_frames_keep_their_sequence_byte():
    import io

    from mcap.reader import make_reader

    from logs.writer_proc import McapSink, mavlink_seq

    frames = [b"\xfd\x09\x00\x00\x2a\x01\x01" + bytes(12), b"\xfe\x09\x2b\x01\x01" + bytes(11), b"\xfd\x01",
              b"", b"\x00\x01\x07"]
    assert [mavlink_seq(f) for f in frames] == [0x2A, 0x2B, 0, 0, 7]
    out = io.BytesIO()
    sink = McapSink(out)
    sink.handle_batch([("channel", 1, "/mavlink/1/from_vehicle", "mavlink2", 0, {})]
                      + [(1, 100 + k, f) for k, f in enumerate(frames)])
    sink._mcap.finish()
    got = [(m.sequence, m.data, m.log_time, m.publish_time) for _, _, m in
           make_reader(io.BytesIO(out.getvalue())).iter_messages(log_time_order=False)]
    assert got == [(mavlink_seq(f), f, 100 + k, 100 + k) for k, f in enumerate(frames)]


def test_frame_fields_and_the_event_shortcut():
    """frame_fields is from_world's frame as plain data; may_have_events is False only where events_between is
    empty, over episodes with lost agents, outcomes and resets."""
    from logs.frame import events_between, frame_fields, may_have_events
    from sim.world import World

    rng = np.random.default_rng(8)
    prev = prev_frame = None
    seen = 0
    for k in range(400):
        f = _frame(rng)
        step = 0 if k % 50 == 0 else k % 50
        alive = np.ones(7, bool) if k % 7 else rng.random(7) < 0.8
        f = WorldFrame(**{**f.__dict__, "step": step, "alive": alive, "outcome": int(k % 50 == 49)})
        world = World.concat([f.to_world(), _frame(rng).to_world()])
        fields = frame_fields(world, 0, f.sim_time_s)
        assert fields == f.fields() and WorldFrame.from_fields(fields).to_json() == f.to_json()
        assert WorldFrame.from_world(world, 0, f.sim_time_s).to_json() == f.to_json()
        events = events_between(prev_frame, f)
        if not may_have_events(prev, fields):
            assert events == []
        seen += bool(events)
        prev, prev_frame = fields, f
    assert seen > 20

"""`swarm replay --to-bridge` on a real `swarm demo` run (lockstep SITL over TCP, real MCAP): the bridge flown
again on the recorded telemetry sends the recorded setpoints byte for byte; an altered policy or an altered
telemetry frame is reported as a difference at the right tick; a checkpoint whose hash is not the logged one is
refused; signatures are left out of the comparison."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from bridge.replay_check import ReplayError, check_setpoints, frame_difference
from bridge.wire import mavlink as M
from logs.reader import open_run
from policies import scripted

ROOT = Path(__file__).resolve().parent.parent.parent
SWARM = str(Path(sys.executable).parent / "swarm")
SEED = 3


def swarm(*args, timeout=120):
    return subprocess.run([SWARM, *map(str, args)], cwd=ROOT, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def demo_log(tmp_path_factory) -> Path:
    """A logged `swarm demo` run: 3 pursuers, a 12 s episode (24 lockstep ticks), seed 3."""
    folder = tmp_path_factory.mktemp("demo")
    scenario = folder / "short.toml"
    scenario.write_text("time_limit_s = 12.0\n")
    done = swarm("demo", "--seed", SEED, "--n-pursuers", 3, "--pursuers", "scripted", "--scenario", scenario,
                 "--out", folder / "run")
    assert done.returncode == 0, done.stderr
    return folder / "run" / "run.mcap"


def test_demo_run_replays_into_the_bridge_byte_for_byte(demo_log):
    done = swarm("replay", demo_log, "--to-bridge")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "MATCH: 72 setpoint frames equal byte for byte" in done.stdout      # 24 ticks x 3 vehicles
    assert "24 ticks" in done.stdout and "all equal" in done.stdout


def test_another_policy_is_reported_at_the_tick_it_departs(demo_log):
    def nudged(world, cfg):
        actions = np.array(scripted.pursuers(world, cfg), dtype=float)
        if world.step[0] >= 9:
            actions[:, 1, 1] += 0.02                 # the second pursuer slot turns a little faster
        return actions

    result = check_setpoints(open_run(demo_log), nudged)
    assert not result.ok and result.ticks == 24
    diff = result.first_difference
    assert diff.tick == 9 and diff.index == 9 and diff.sysid == 2
    assert diff.field in ("vx", "vy", "yaw") and diff.recorded != diff.replayed
    same = check_setpoints(open_run(demo_log), scripted.pursuers)
    assert same.ok and same.first_difference is None and sum(same.compared.values()) == 72


def _rewrite(src: Path, dst: Path, edit) -> None:
    """Copy an MCAP file record by record, passing each message through edit(topic, data, k) -> data."""
    with open(src, "rb") as f, open(dst, "wb") as g:
        reader = make_reader(f)
        header = reader.get_header()
        w = Writer(g, compression=CompressionType.ZSTD)
        w.start(profile=header.profile, library=header.library)
        for m in reader.iter_metadata():
            w.add_metadata(m.name, m.metadata)
        schemas, channels, counts = {0: 0}, {}, {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if schema is not None and schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding,
                                                          schemas[channel.schema_id], channel.metadata)
            k = counts[channel.topic] = counts.get(channel.topic, -1) + 1
            w.add_message(channels[channel.id], message.log_time, edit(channel.topic, message.data, k),
                          message.publish_time, message.sequence)
        w.finish()


def test_an_altered_telemetry_frame_is_reported(demo_log, tmp_path):
    codec = M.MAVLink(None)
    sent = [codec.decode(bytearray(m.data)) for m in open_run(demo_log).messages({"/mavlink/3/to_vehicle"})]
    t10 = [m for m in sent if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"][10].time_boot_ms
    altered_at = []

    def edit(topic, data, k):
        if topic != "/mavlink/3/from_vehicle":
            return data
        msg = codec.decode(bytearray(data))
        if msg.get_type() == "LOCAL_POSITION_NED" and msg.time_boot_ms == t10 and not altered_at:
            altered_at.append(msg.time_boot_ms)
            msg.x += 5.0                                # vehicle 3 reports itself 5 m further north at tick 10
            out = M.MAVLink(None, srcSystem=data[5], srcComponent=data[6])
            out.seq = data[4]
            return bytes(msg.pack(out))
        return data

    altered = tmp_path / "altered.mcap"
    _rewrite(demo_log, altered, edit)
    assert altered_at, f"the demo run has no LOCAL_POSITION_NED at {t10} ms from vehicle 3"
    result = check_setpoints(open_run(altered), scripted.pursuers)
    assert not result.ok
    diff = result.first_difference
    assert diff.tick == 10 and diff.time_boot_ms == t10 and diff.field in ("vx", "vy", "yaw")
    done = swarm("replay", altered, "--to-bridge")
    assert done.returncode == 1 and "MISMATCH" in done.stdout and "first difference: tick 10" in done.stdout


def test_a_log_not_flown_by_the_bridge_is_refused(tmp_path):
    from tests.logs.runs import write_demo_run

    write_demo_run(tmp_path / "run.mcap", steps=5)
    with pytest.raises(ReplayError, match="swarm.bridge"):
        check_setpoints(open_run(tmp_path / "run.mcap"), scripted.pursuers)
    done = swarm("replay", tmp_path / "run.mcap", "--to-bridge")
    assert done.returncode != 0 and "not flown by the bridge" in done.stderr


def test_a_checkpoint_that_is_not_the_logged_one_is_refused(tmp_path):
    from logs.metadata import file_sha256
    from swarm.cli import UserError
    from swarm.commands.replay import policy_of

    ckpt = tmp_path / "pursuer.pt"
    ckpt.write_bytes(b"the weights that flew")
    flown = file_sha256(ckpt)
    ckpt.write_bytes(b"weights trained since")
    log = SimpleNamespace(path=tmp_path / "run.mcap",
                          metadata={"policy": f"pursuers={ckpt} evader=scripted", "policy_checkpoint_sha256": flown})
    with pytest.raises(UserError, match="is not the one the run flew"):
        policy_of(log, None)
    log.metadata["policy_checkpoint_sha256"] = ""
    with pytest.raises(UserError, match="logged no sha256"):
        policy_of(log, None)


def test_signature_blocks_are_not_compared_but_everything_else_is():
    def frame(yaw, timestamp, sign=True):
        codec = M.MAVLink(None, srcSystem=255, srcComponent=191)
        if sign:
            codec.signing.secret_key = bytes(range(32))
            codec.signing.sign_outgoing = True
            codec.signing.timestamp = timestamp
        return bytes(M.MAVLink_set_position_target_local_ned_message(
            1000, 2, 1, M.MAV_FRAME_LOCAL_NED, 0x09C7, 0, 0, 0, 1.0, 2.0, 0, 0, 0, 0, yaw, 0).pack(codec))

    a, b = frame(0.5, 1000), frame(0.5, 987654)
    assert a != b and a[:-13] == b[:-13]                            # only the signature block differs
    assert frame_difference(a, b) is None
    assert frame_difference(a, frame(0.5, 0, sign=False)) is None   # same header fields, payload; CRC not comparable
    field, rec, rep = frame_difference(a, frame(0.25, 1000))
    assert (field, rec, rep) == ("yaw", 0.5, 0.25)
    c = bytearray(a)
    c[4] = (c[4] + 1) % 256
    assert frame_difference(a, bytes(c))[0] == "seq"

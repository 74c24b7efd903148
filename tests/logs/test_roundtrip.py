"""Every channel of a real run log, read back with the mcap library and checked against its own schema."""

import json

import jsonschema
import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader
from pymavlink.dialects.v20 import ardupilotmega as mav

from logs import schemas as S
from logs.frame import WorldFrame
from logs.reader import open_run


def _problem(value, schema: dict) -> str | None:
    """The first way `value` breaks `schema` (by the JSON Schema validator its $schema names), or None."""
    validator = jsonschema.validators.validator_for(schema, default=jsonschema.Draft202012Validator)
    validator.check_schema(schema)
    error = next(iter(validator(schema).iter_errors(value)), None)
    return None if error is None else f"{error.json_path}: {error.message}"


def _proto_class(schema):
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


def test_every_channel_validates_against_its_schema(demo_run):
    seen = {}
    with open(demo_run, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary.statistics.message_count > 0
        classes = {}
        for schema, channel, message in reader.iter_messages():
            seen[channel.topic] = seen.get(channel.topic, 0) + 1
            assert channel.metadata["schema_version"] == str(S.LOG_SCHEMA_VERSION)
            if channel.message_encoding == "json":
                assert schema.encoding == "jsonschema"
                problem = _problem(json.loads(message.data), json.loads(schema.data))
                assert problem is None, f"{channel.topic}: {problem}"
            elif channel.message_encoding == "protobuf":
                cls = classes.setdefault(schema.id, _proto_class(schema))
                msg = cls.FromString(message.data)
                assert msg.SerializeToString() == message.data
            else:
                assert channel.message_encoding == S.MAVLINK_ENCODING and schema is None
                assert channel.metadata["dialect"] == "ardupilotmega"
                parser = mav.MAVLink(None)
                parsed = parser.parse_buffer(message.data)
                assert parsed and len(parsed) == 1, "exactly one valid MAVLink frame (CRC checked)"
                if channel.metadata["direction"] == "from_vehicle":
                    assert parsed[0].get_srcSystem() == int(channel.metadata["sysid"])
                else:
                    assert parsed[0].target_system == int(channel.metadata["sysid"])
    expected = {S.T_WORLD_STATE, S.T_WORLD_EVENTS, S.T_SCENE, S.T_POSES, S.T_TRANSFORMS, S.T_LOG, S.T_OBSERVATIONS,
                S.T_ACTIONS, S.T_REWARDS, S.T_SETPOINTS, S.T_LINK_EVENTS, S.T_TRAIN_METRICS, S.T_EVAL,
                "/vehicle/2/telemetry", "/vehicle/3/telemetry", "/mavlink/2/from_vehicle", "/mavlink/2/to_vehicle",
                "/mavlink/3/from_vehicle", "/mavlink/3/to_vehicle"}
    assert expected <= set(seen), f"missing channels: {expected - set(seen)}"


def test_metadata_record_and_run_end(demo_run):
    run = open_run(demo_run)
    meta = run.metadata
    for key in ("log_schema_version", "command", "scenario_config", "seed", "policy", "policy_checkpoint_sha256",
                "package_versions", "git_commit"):
        assert key in meta
    assert json.loads(meta["scenario_config"])["width_m"] == 500.0
    assert "numpy" in json.loads(meta["package_versions"])
    assert meta["seed"] == "3"
    assert not run.cut_short and run.end["status"] == "completed" and run.end["dropped"] == "0"


def test_world_state_round_trips_exactly(tmp_path):
    from sim.config import ScenarioConfig
    from sim.scenario import sample_worlds
    from logs.runlog import RunLog

    cfg = ScenarioConfig()
    world = sample_worlds(cfg, np.random.default_rng(11), 3)
    with RunLog.open(tmp_path / "w.mcap", {"command": "test"}, cfg=cfg, world_index=2) as log:
        log.log_world(world, cfg, sim_time_s=1.25)
    (msg,) = list(open_run(tmp_path / "w.mcap").messages({S.T_WORLD_STATE}))
    frame = WorldFrame.from_json(msg.decoded)
    want = WorldFrame.from_world(world, 2, 1.25)
    for name in ("pos_m", "speed_m_s", "heading_rad", "alive", "present", "slot", "nfz_center_m", "nfz_radius_m"):
        np.testing.assert_array_equal(getattr(frame, name), getattr(want, name))
    assert frame.world_index == 2 and frame.sim_time_s == 1.25


def test_events_are_logged(demo_run):
    kinds = [m.decoded["kind"] for m in open_run(demo_run).messages({S.T_WORLD_EVENTS})]
    assert kinds[0] == "episode_start"
    assert any(k in ("captured", "breached", "timeout", "evader_lost") for k in kinds)
    links = [m.decoded["kind"] for m in open_run(demo_run).messages({S.T_LINK_EVENTS})]
    assert links == ["lost", "recovered"]


def test_every_log_schema_is_a_valid_json_schema():
    """Each of the log's JSON schemas is well formed for the validator its $schema names (the reference one)."""
    assert len(S.JSON_SCHEMAS) >= 10
    for name, schema in S.JSON_SCHEMAS.items():
        validator = jsonschema.validators.validator_for(schema, default=jsonschema.Draft202012Validator)
        validator.check_schema(schema)
        assert _problem({}, schema) is not None or not schema.get("required"), name

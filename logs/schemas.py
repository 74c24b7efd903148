"""Channel names and message schemas of a swarm run log (documented in docs/LOG_SCHEMA.md).

Every project message is JSON with a JSON Schema (MCAP schema encoding `jsonschema`, message encoding `json`);
world geometry is also written as standard Foxglove protobuf messages; raw MAVLink frames use the custom
message encoding `mavlink2` (no schema). `LOG_SCHEMA_VERSION` changes whenever a schema changes in a way a
reader must know about; it is in the run metadata and in every channel's metadata.
"""

from __future__ import annotations

import json

LOG_SCHEMA_VERSION = 2
PROFILE = "swarm"
METADATA_RUN = "swarm.run"        # MCAP metadata record written at open
METADATA_END = "swarm.run_end"    # written at a clean close; missing means the run was cut short
MAVLINK_ENCODING = "mavlink2"

# -- topics -----------------------------------------------------------------------------------------
T_WORLD_STATE = "/world/state"          # swarm.WorldState (json)
T_WORLD_EVENTS = "/world/events"        # swarm.WorldEvent (json)
T_SCENE = "/world/scene"                # foxglove.SceneUpdate (protobuf)
T_POSES = "/world/poses"                # foxglove.PosesInFrame (protobuf)
T_TRANSFORMS = "/world/transforms"      # foxglove.FrameTransforms (protobuf)
T_LOG = "/log"                          # foxglove.Log (protobuf)
T_OBSERVATIONS = "/rl/observations"     # swarm.Observations (json)
T_ACTIONS = "/rl/actions"               # swarm.Actions (json)
T_REWARDS = "/rl/rewards"               # swarm.Rewards (json)
T_SETPOINTS = "/control/setpoints"      # swarm.Setpoint (json)
T_LINK_EVENTS = "/link/events"          # swarm.LinkEvent (json)
T_TRAIN_METRICS = "/train/metrics"      # swarm.TrainMetrics (json)
T_EVAL = "/eval/summary"                # swarm.EvalSummary (json)


def telemetry_topic(sysid: int) -> str:
    """swarm.Telemetry (json): MAVLink messages from one vehicle, decoded."""
    return f"/vehicle/{int(sysid)}/telemetry"


def mavlink_topic(sysid: int, direction: str) -> str:
    """Raw MAVLink frames (mavlink2 encoding); direction is `from_vehicle` or `to_vehicle`."""
    if direction not in MAVLINK_DIRECTIONS:
        raise ValueError(f"direction {direction!r}: expected one of {', '.join(MAVLINK_DIRECTIONS)}")
    return f"/mavlink/{int(sysid)}/{direction}"


MAVLINK_DIRECTIONS = ("from_vehicle", "to_vehicle")

# -- JSON schemas -----------------------------------------------------------------------------------
_NUM = {"type": "number"}
_INT = {"type": "integer"}
_BOOL = {"type": "boolean"}
_STR = {"type": "string"}


def _arr(item: dict, **kw) -> dict:
    return {"type": "array", "items": item, **kw}


def _obj(props: dict, required: list[str] | None = None, extra: dict | bool = False) -> dict:
    return {"type": "object", "properties": props, "required": list(props) if required is None else required,
            "additionalProperties": extra}


_VEC2 = _arr(_NUM, minItems=2, maxItems=2)
_STAMP = {"sim_time_s": _NUM, "step": _INT, "world_index": _INT}
OUTCOMES = ["running", "captured", "breached", "timeout", "evader_lost"]
EVENT_KINDS = ["episode_start", "lost", "captured", "breached", "timeout", "evader_lost"]
LINK_EVENT_KINDS = ["connected", "lost", "recovered", "mode_change", "failsafe", "armed", "disarmed", "other"]

JSON_SCHEMAS: dict[str, dict] = {
    "swarm.WorldState": _obj({
        **_STAMP,
        "pos_m": _arr(_VEC2), "speed_m_s": _arr(_NUM), "heading_rad": _arr(_NUM),
        "alive": _arr(_BOOL), "present": _arr(_BOOL), "slot": _arr(_INT), "n_slots": _INT,
        "pa_center_m": _VEC2, "pa_radius_m": _NUM,
        "nfz_center_m": _arr(_VEC2), "nfz_radius_m": _arr(_NUM), "nfz_present": _arr(_BOOL),
        "outcome": {"type": "string", "enum": OUTCOMES},
    }),
    "swarm.WorldEvent": _obj({**_STAMP, "kind": {"type": "string", "enum": EVENT_KINDS}, "agent": _INT,
                              "where_m": _VEC2, "text": _STR}),
    "swarm.Observations": _obj({**_STAMP, "obs": _arr(_arr(_NUM)), "fields": _arr(_STR)}, required=[*_STAMP, "obs"]),
    "swarm.Actions": _obj({**_STAMP, "accel_m_s2": _arr(_NUM), "heading_rate_rad_s": _arr(_NUM)}),
    "swarm.Rewards": _obj({**_STAMP, "reward": _arr(_NUM)}),
    "swarm.Telemetry": _obj({"sysid": _INT, "time_s": _NUM, "msg_type": _STR,
                             "fields": {"type": "object"}}),
    "swarm.Setpoint": _obj({"sysid": _INT, "time_s": _NUM, "kind": _STR,
                            "fields": {"type": "object", "additionalProperties": _NUM}}),
    "swarm.LinkEvent": _obj({"sysid": _INT, "time_s": _NUM, "kind": {"type": "string", "enum": LINK_EVENT_KINDS},
                             "detail": _STR}),
    "swarm.TrainMetrics": _obj({
        "generation": _INT, "wall_time_s": _NUM,
        "fitness": _arr(_NUM), "elite": {"type": ["integer", "null"]},
        "success_rate": {"type": ["number", "null"]},
        "losses": {"type": "object", "additionalProperties": _NUM},
        "scalars": {"type": "object", "additionalProperties": _NUM},
    }, required=["generation", "wall_time_s"]),
    "swarm.EvalSummary": _obj({"name": _STR, "columns": _arr(_STR),
                               "rows": _arr({"type": "object"})}),
}

for _name, _schema in JSON_SCHEMAS.items():
    _schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    _schema["title"] = _name
    _schema["$id"] = f"swarm/{_name}/v{LOG_SCHEMA_VERSION}"


def schema_bytes(name: str) -> bytes:
    return json.dumps(JSON_SCHEMAS[name], sort_keys=True).encode()

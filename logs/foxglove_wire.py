"""The per-step Foxglove messages (`/world/scene`, `/world/poses`, `/world/transforms`) encoded straight to bytes.

`logs.foxglove_msgs` builds the same messages as protobuf objects; building seven arrow entities, seven poses and
seven transforms as objects every step was most of the writer process's work. Here each agent's pose is packed
with one `struct` call into the protobuf wire format, and the parts that do not change (the frame ids, the entity
ids, an arrow's sizes and colour) are serialised once, by the protobuf library itself. The bytes are the ones
`foxglove_msgs.<fn>(...).SerializeToString()` gives (tests/logs/test_fast_encoding.py checks it on random,
zero, negative-zero and non-finite values): proto3 leaves out a double whose bits are all zero, so a pose with a
zero coordinate is serialised by the library instead of the packed layout.

Wire format used: a field is a tag byte `(number << 3) | wire_type` (1: 64-bit, 2: length-delimited) then, for
length-delimited fields, a varint length; fields are written in field-number order (as the library does).
"""

from __future__ import annotations

import math
import struct
from functools import lru_cache

from foxglove_schemas_protobuf.ArrowPrimitive_pb2 import ArrowPrimitive
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3

from logs import foxglove_msgs as fox
from logs import style
from logs.frame import WorldFrame

# Vector3 {x (1), y (2)} then Quaternion {z (3), w (4)}, each a length-delimited field of 18 bytes, under the tags
# of the message holding them: Pose {position (1), orientation (2)}, FrameTransform {translation (4), rotation (5)}.
_PAIR = struct.Struct("<BBBdBdBBBdBd")
_POSE_TAGS = (0x0A, 0x12)
_TRANSFORM_TAGS = (0x22, 0x2A)


def _varint(n: int) -> bytes:
    out = bytearray()
    while n >= 0x80:
        out.append((n & 0x7F) | 0x80)
        n >>= 7
    out.append(n)
    return bytes(out)


def _field(tag: int, body: bytes) -> bytes:
    """A length-delimited field (tag byte < 0x80)."""
    n = len(body)
    return (bytes((tag, n)) if n < 0x80 else bytes((tag,)) + _varint(n)) + body


def _stamp_field(time_ns: int) -> bytes:
    """Field 1 (`timestamp`) of the message: google.protobuf.Timestamp."""
    return _field(0x0A, fox.timestamp(time_ns).SerializeToString())


def _pair(tags: tuple[int, int], x: float, y: float, heading_rad: float) -> bytes:
    """Position (x, y, 0) and yaw quaternion (0, 0, sin(h/2), cos(h/2)) as the two fields `tags` of a message."""
    half = 0.5 * heading_rad
    qz, qw = math.sin(half), math.cos(half)
    if x and y and qz and qw:            # all four non-zero (NaN counts as non-zero, as its bits do): packed
        return _PAIR.pack(tags[0], 0x12, 0x09, x, 0x11, y, tags[1], 0x12, 0x19, qz, 0x21, qw)
    return (_field(tags[0], Vector3(x=x, y=y, z=0.0).SerializeToString())
            + _field(tags[1], Quaternion(x=0.0, y=0.0, z=qz, w=qw).SerializeToString()))


@lru_cache(maxsize=None)
def _arrow_tail(rgba: tuple) -> bytes:
    """ArrowPrimitive fields 2..6 (sizes and colour): the arrow without its pose, as the library writes it."""
    return ArrowPrimitive(shaft_length=style.HEADING_LENGTH_M * 0.6, shaft_diameter=2.0,
                          head_length=style.HEADING_LENGTH_M * 0.4, head_diameter=5.0,
                          color=fox.COLORS[rgba]).SerializeToString()


@lru_cache(maxsize=None)
def _entity_head(agent: int) -> bytes:
    """SceneEntity fields 2 and 3: frame_id `enu`, id `uav_<agent>`."""
    return SceneEntity(frame_id=fox.WORLD_FRAME_ID, id=f"uav_{agent}").SerializeToString()


@lru_cache(maxsize=None)
def _transform_head(agent: int) -> bytes:
    """FrameTransform fields 2 and 3: parent `enu`, child `uav_<agent>`."""
    return FrameTransform(parent_frame_id=fox.WORLD_FRAME_ID, child_frame_id=f"uav_{agent}").SerializeToString()


_FRAME_ID_FIELD = _field(0x12, fox.WORLD_FRAME_ID.encode())


def scene_update(frame: WorldFrame, time_ns: int, width_m: float, height_m: float, static: bool = True,
                 deleted: list[int] = ()) -> bytes:
    """`foxglove_msgs.scene_update(...).SerializeToString()`: SceneUpdate {deletions (1), entities (2)}."""
    parts = []
    if deleted or static:                # rare (a new episode, a moved zone, a lost agent): built by the library
        whole = fox.scene_update(frame, time_ns, width_m, height_m, static=static, deleted=deleted)
        head = fox.SceneUpdate(deletions=whole.deletions, entities=whole.entities[:1] if static else [])
        parts.append(head.SerializeToString())
    stamp = _stamp_field(time_ns)
    pos, heading, alive, present = (frame.pos_m.tolist(), frame.heading_rad.tolist(), frame.alive.tolist(),
                                    frame.present.tolist())
    evader = frame.evader
    for a in range(frame.n_agents):
        if not present[a]:
            continue
        rgba = style.LOST_RGBA if not alive[a] else style.EVADER_RGBA if a == evader else style.PURSUER_RGBA
        arrow = _field(0x0A, _pair(_POSE_TAGS, pos[a][0], pos[a][1], heading[a])) + _arrow_tail(rgba)
        parts.append(_field(0x12, stamp + _entity_head(a) + _field(0x3A, arrow)))
    return b"".join(parts)


def poses_in_frame(frame: WorldFrame, time_ns: int) -> bytes:
    """`foxglove_msgs.poses_in_frame(...).SerializeToString()`: PosesInFrame {timestamp, frame_id, poses (3)}."""
    pos, heading = frame.pos_m.tolist(), frame.heading_rad.tolist()
    parts = [_stamp_field(time_ns), _FRAME_ID_FIELD]
    for (x, y), h in zip(pos, heading):
        parts.append(_field(0x1A, _pair(_POSE_TAGS, x, y, h)))
    return b"".join(parts)


def frame_transforms(frame: WorldFrame, time_ns: int) -> bytes:
    """`foxglove_msgs.frame_transforms(...).SerializeToString()`: FrameTransforms {transforms (1)}."""
    stamp = _stamp_field(time_ns)
    pos, heading, present = frame.pos_m.tolist(), frame.heading_rad.tolist(), frame.present.tolist()
    parts = []
    for a in range(frame.n_agents):
        if present[a]:
            body = stamp + _transform_head(a) + _pair(_TRANSFORM_TAGS, pos[a][0], pos[a][1], heading[a])
            parts.append(_field(0x0A, body))
    return b"".join(parts)


def step_messages(frame: WorldFrame, time_ns: int, width_m: float, height_m: float, static: bool = True,
                  deleted: list[int] = ()) -> tuple[bytes, bytes, bytes]:
    """(scene_update, poses_in_frame, frame_transforms) of one step, each agent's pose packed once for all three."""
    pos, heading, alive, present = (frame.pos_m.tolist(), frame.heading_rad.tolist(), frame.alive.tolist(),
                                    frame.present.tolist())
    stamp = _stamp_field(time_ns)
    scene = []
    if deleted or static:
        whole = fox.scene_update(frame, time_ns, width_m, height_m, static=static, deleted=deleted)
        scene.append(fox.SceneUpdate(deletions=whole.deletions,
                                     entities=whole.entities[:1] if static else []).SerializeToString())
    poses, transforms = [stamp, _FRAME_ID_FIELD], []
    evader = frame.evader
    for a, ((x, y), h) in enumerate(zip(pos, heading)):
        pose = _pair(_POSE_TAGS, x, y, h)
        poses.append(_field(0x1A, pose))
        if present[a]:
            rgba = style.LOST_RGBA if not alive[a] else style.EVADER_RGBA if a == evader else style.PURSUER_RGBA
            scene.append(_field(0x12, stamp + _entity_head(a) + _field(0x3A, _field(0x0A, pose) + _arrow_tail(rgba))))
            transforms.append(_field(0x0A, stamp + _transform_head(a) + _pair(_TRANSFORM_TAGS, x, y, h)))
    return b"".join(scene), b"".join(poses), b"".join(transforms)


__all__ = ["scene_update", "poses_in_frame", "frame_transforms", "step_messages"]

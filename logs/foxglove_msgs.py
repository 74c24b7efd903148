"""Foxglove protobuf messages for one world frame: the scene, the poses, the frame tree and log lines.

Frames: `enu` is the world (x east, y north, z up, metres); `uav_<i>` is agent i (x along its heading).
"""

from __future__ import annotations

import math

import numpy as np
from foxglove_schemas_protobuf.ArrowPrimitive_pb2 import ArrowPrimitive
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CylinderPrimitive_pb2 import CylinderPrimitive
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneEntityDeletion_pb2 import SceneEntityDeletion
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.timestamp_pb2 import Timestamp

from logs import style
from logs.frame import WorldFrame

WORLD_FRAME_ID = "enu"
PROTO_TYPES = {"scene": SceneUpdate, "poses": PosesInFrame, "transforms": FrameTransforms, "log": Log}
LOG_LEVEL = {"debug": Log.DEBUG, "info": Log.INFO, "warning": Log.WARNING, "error": Log.ERROR, "fatal": Log.FATAL}


def timestamp(time_ns: int) -> Timestamp:
    """A message's time stamp (also `logs.foxglove_wire`'s)."""
    return Timestamp(seconds=time_ns // 1_000_000_000, nanos=time_ns % 1_000_000_000)


def _color(rgba) -> Color:
    r, g, b, a = style.unit(rgba)
    return Color(r=r, g=g, b=b, a=a)


# the agents' colours, made once (shared with logs.foxglove_wire)
COLORS = {rgba: _color(rgba) for rgba in (style.EVADER_RGBA, style.PURSUER_RGBA, style.LOST_RGBA)}


def _yaw_quat(heading_rad: float) -> Quaternion:
    half = 0.5 * heading_rad
    return Quaternion(x=0.0, y=0.0, z=math.sin(half), w=math.cos(half))


def _pose(x: float, y: float, heading_rad: float = 0.0) -> Pose:
    return Pose(position=Vector3(x=x, y=y, z=0.0), orientation=_yaw_quat(heading_rad))


def _disc(x: float, y: float, radius_m: float, rgba) -> CylinderPrimitive:
    d = 2.0 * radius_m
    return CylinderPrimitive(pose=_pose(x, y), size=Vector3(x=d, y=d, z=1.0), bottom_scale=1.0, top_scale=1.0,
                             color=_color(rgba))


def scene_update(frame: WorldFrame, time_ns: int, width_m: float, height_m: float, static: bool = True,
                 deleted: list[int] = ()) -> SceneUpdate:
    """Each agent present (arrow along its heading, entity `uav_<i>`), in the `enu` frame; with `static`, also the
    entity `battlefield` (outline, PA and NFZ discs). `deleted`: agents whose entity is removed (no longer present).
    Entities persist until replaced (lifetime 0), so the static entity need only be sent when it changes."""
    stamp = timestamp(time_ns)
    entities = []
    if static:
        field = LinePrimitive(type=LinePrimitive.LINE_LOOP, pose=_pose(0, 0), thickness=1.0,
                              color=_color(style.BATTLEFIELD_RGBA),
                              points=[Point3(x=x, y=y, z=0) for x, y in
                                      ((0, 0), (width_m, 0), (width_m, height_m), (0, height_m))])
        zones = [_disc(*frame.pa_center_m.tolist(), frame.pa_radius_m, style.PA_RGBA)]
        zones += [_disc(c[0], c[1], r, style.NFZ_RGBA) for c, r, p in
                  zip(frame.nfz_center_m.tolist(), frame.nfz_radius_m.tolist(), frame.nfz_present.tolist()) if p]
        entities.append(SceneEntity(timestamp=stamp, frame_id=WORLD_FRAME_ID, id="battlefield", lines=[field],
                                    cylinders=zones))
    pos, heading, alive = frame.pos_m.tolist(), frame.heading_rad.tolist(), frame.alive.tolist()
    evader = frame.evader
    for a in np.flatnonzero(frame.present).tolist():
        rgba = style.LOST_RGBA if not alive[a] else style.EVADER_RGBA if a == evader else style.PURSUER_RGBA
        arrow = ArrowPrimitive(pose=_pose(pos[a][0], pos[a][1], heading[a]), shaft_length=style.HEADING_LENGTH_M * 0.6,
                               shaft_diameter=2.0, head_length=style.HEADING_LENGTH_M * 0.4, head_diameter=5.0,
                               color=COLORS[rgba])
        entities.append(SceneEntity(timestamp=stamp, frame_id=WORLD_FRAME_ID, id=f"uav_{a}", arrows=[arrow]))
    deletions = [SceneEntityDeletion(timestamp=stamp, type=SceneEntityDeletion.MATCHING_ID, id=f"uav_{a}")
                 for a in deleted]
    return SceneUpdate(deletions=deletions, entities=entities)


def poses_in_frame(frame: WorldFrame, time_ns: int) -> PosesInFrame:
    """Pose of every agent present (dead ones included, so indices stay stable), in `enu`."""
    pos, heading = frame.pos_m.tolist(), frame.heading_rad.tolist()
    return PosesInFrame(timestamp=timestamp(time_ns), frame_id=WORLD_FRAME_ID,
                        poses=[_pose(pos[a][0], pos[a][1], heading[a]) for a in range(frame.n_agents)])


def frame_transforms(frame: WorldFrame, time_ns: int) -> FrameTransforms:
    """enu -> uav_<i> for every agent present."""
    stamp = timestamp(time_ns)
    pos, heading = frame.pos_m.tolist(), frame.heading_rad.tolist()
    return FrameTransforms(transforms=[
        FrameTransform(timestamp=stamp, parent_frame_id=WORLD_FRAME_ID, child_frame_id=f"uav_{a}",
                       translation=Vector3(x=pos[a][0], y=pos[a][1], z=0.0), rotation=_yaw_quat(heading[a]))
        for a in np.flatnonzero(frame.present).tolist()])


def log_line(text: str, time_ns: int, level: str = "info", name: str = "swarm") -> Log:
    return Log(timestamp=timestamp(time_ns), level=LOG_LEVEL[level], message=text, name=name)

"""The battlefield as the vehicles serve it: the fence (NFZs: MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION items, mission
type FENCE) and the PA (the first MAV_CMD_NAV_RALLY_POINT, mission type RALLY; its radius from the SIM_PA_RADIUS
parameter where the vehicle has it, else the scenario's). Downloaded with the mission protocol
(MISSION_REQUEST_LIST -> MISSION_COUNT, MISSION_REQUEST_INT -> MISSION_ITEM_INT per item, MISSION_ACK);
lat/lon converted to ENU around the EKF origin with `sim.frames` only."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bridge.errors import FenceError
from bridge.swarm_link import SwarmLink
from bridge.vehicle import VehicleState
from bridge.wire import AUTOPILOT_COMPID, mavlink as M
from sim import frames

GLOBAL_FRAMES = {M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                 M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                 M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}


@dataclass(frozen=True)
class Field:
    """The fixed parts of the world, ENU metres."""

    pa_center_enu_m: tuple[float, float]
    pa_radius_m: float
    nfz_center_enu_m: np.ndarray     # [K, 2]
    nfz_radius_m: np.ndarray         # [K]
    skipped_items: int = 0           # fence items that are not exclusion circles (not part of the task)


def download(link: SwarmLink, vehicle: VehicleState, mission_type: int, timeout_s: float = 1.0) -> list:
    """Every item of one mission type; FenceError naming the vehicle and what failed."""
    what = {M.MAV_MISSION_TYPE_FENCE: "fence", M.MAV_MISSION_TYPE_RALLY: "rally points"}.get(mission_type, "mission")

    def reply_of(kind: str, seq: int | None = None):
        def match(m) -> bool:
            if m.get_type() == "MISSION_ACK" and m.mission_type == mission_type:
                return True
            return (m.get_type() == kind and m.mission_type == mission_type
                    and (seq is None or m.seq == seq))
        return match

    count = link.request(vehicle, M.MAVLink_mission_request_list_message(vehicle.sysid, AUTOPILOT_COMPID,
                                                                       mission_type),
                         reply_of("MISSION_COUNT"), timeout_s)
    if count is None:
        raise FenceError(f"{vehicle.name}: no answer to the {what} download (MISSION_REQUEST_LIST)")
    if count.get_type() == "MISSION_ACK":
        raise FenceError(f"{vehicle.name}: {what} download refused ({_ack_name(count.type)})")
    items = []
    for seq in range(int(count.count)):
        item = link.request(vehicle, M.MAVLink_mission_request_int_message(vehicle.sysid, AUTOPILOT_COMPID, seq,
                                                                         mission_type),
                            reply_of("MISSION_ITEM_INT", seq), timeout_s)
        if item is None:
            raise FenceError(f"{vehicle.name}: {what} item {seq} of {count.count} never came")
        if item.get_type() == "MISSION_ACK":
            raise FenceError(f"{vehicle.name}: {what} item {seq} refused ({_ack_name(item.type)})")
        items.append(item)
    link.send(vehicle, M.MAVLink_mission_ack_message(vehicle.sysid, AUTOPILOT_COMPID, M.MAV_MISSION_ACCEPTED,
                                                     mission_type))
    return items


def _ack_name(result: int) -> str:
    entry = M.enums["MAV_MISSION_RESULT"].get(result)
    return entry.name if entry is not None else str(result)


def _enu(item, origin_deg: tuple[float, float]) -> tuple[float, float]:
    east, north = frames.geodetic_to_enu(item.x / 1e7, item.y / 1e7, *origin_deg)
    return float(east), float(north)


def field_from_items(fence: list, rally: list, origin_deg: tuple[float, float], pa_radius_m: float,
                     where: str) -> Field:
    circles = [it for it in fence if it.command == M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION and it.frame in GLOBAL_FRAMES]
    centers = np.array([_enu(it, origin_deg) for it in circles]).reshape(-1, 2)
    radii = np.array([float(it.param1) for it in circles])
    if (radii <= 0).any():
        raise FenceError(f"{where}: an NFZ exclusion circle has radius {radii.min()} m")
    points = [it for it in rally if it.command == M.MAV_CMD_NAV_RALLY_POINT and it.frame in GLOBAL_FRAMES]
    if not points:
        raise FenceError(f"{where}: no rally point, so the protected asset (PA) is unknown; the PA is served as "
                         f"rally point 0")
    return Field(_enu(points[0], origin_deg), float(pa_radius_m), centers, radii, len(fence) - len(circles))

"""The NFZs and the PA as mission items, and the download half of the MAVLink mission protocol.

- Fence (mission_type FENCE): one MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION per present NFZ, in world order:
  param1 radius (m), x/y latitude/longitude in degrees * 1e7, frame GLOBAL.
- Rally (mission_type RALLY): one MAV_CMD_NAV_RALLY_POINT at the PA centre (frame GLOBAL_RELATIVE_ALT, z the
  flight altitude). The PA radius is the read-only parameter SIM_PA_RADIUS (rally points carry no radius).
- Mission (mission_type MISSION): empty.
Download: MISSION_REQUEST_LIST -> MISSION_COUNT; MISSION_REQUEST_INT (or the legacy MISSION_REQUEST) -> the item;
the client ends with MISSION_ACK. Uploads and clears are refused with MISSION_ACK DENIED: the world is fixed for
the episode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.sitl.geo import DEG_E7, Origin
from sim.sitl.wire import mavlink
from sim.world import World

FENCE, RALLY, MISSION = mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY, mavlink.MAV_MISSION_TYPE_MISSION


@dataclass(frozen=True)
class Item:
    command: int
    frame: int
    lat_e7: int
    lon_e7: int
    z_m: float
    param1: float = 0.0


def fence_items(world: World, origin: Origin) -> list[Item]:
    """The exclusion circles of world row 0."""
    items = []
    for center, radius, present in zip(world.nfz_center_m[0], world.nfz_radius_m[0], world.nfz_present[0]):
        if present:
            lat, lon = origin.to_deg_e7(center)
            items.append(Item(mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, mavlink.MAV_FRAME_GLOBAL, lat, lon, 0.0,
                              param1=float(radius)))
    return items


def rally_items(world: World, origin: Origin, alt_m: float) -> list[Item]:
    """The PA centre of world row 0 as a rally point."""
    lat, lon = origin.to_deg_e7(np.asarray(world.pa_center_m[0]))
    return [Item(mavlink.MAV_CMD_NAV_RALLY_POINT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, lat, lon, alt_m)]


class MissionStore:
    """The item lists a vehicle serves, by mission type, and the replies to the download protocol."""

    def __init__(self) -> None:
        self.items: dict[int, list[Item]] = {FENCE: [], RALLY: [], MISSION: []}

    def load(self, fence: list[Item], rally: list[Item]) -> None:
        self.items = {FENCE: list(fence), RALLY: list(rally), MISSION: []}

    def count_reply(self, msg, target: tuple[int, int]):
        mission_type = int(getattr(msg, "mission_type", MISSION))
        if mission_type not in self.items:
            return self.ack(target, mavlink.MAV_MISSION_UNSUPPORTED, mission_type), False
        return mavlink.MAVLink_mission_count_message(
            target[0], target[1], len(self.items[mission_type]), mission_type), True

    def item_reply(self, msg, target: tuple[int, int], as_int: bool):
        """MISSION_ITEM_INT (or MISSION_ITEM for the legacy request) for msg.seq, or a MISSION_ACK error."""
        mission_type = int(getattr(msg, "mission_type", MISSION))
        items = self.items.get(mission_type)
        if items is None:
            return self.ack(target, mavlink.MAV_MISSION_UNSUPPORTED, mission_type), False
        seq = int(msg.seq)
        if not 0 <= seq < len(items):
            return self.ack(target, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type), False
        it = items[seq]
        if as_int:
            return mavlink.MAVLink_mission_item_int_message(
                target[0], target[1], seq, it.frame, it.command, 0, 1, it.param1, 0, 0, 0,
                it.lat_e7, it.lon_e7, it.z_m, mission_type), True
        return mavlink.MAVLink_mission_item_message(
            target[0], target[1], seq, it.frame, it.command, 0, 1, it.param1, 0, 0, 0,
            it.lat_e7 / DEG_E7, it.lon_e7 / DEG_E7, it.z_m, mission_type), True

    @staticmethod
    def ack(target: tuple[int, int], result: int, mission_type: int):
        return mavlink.MAVLink_mission_ack_message(target[0], target[1], result, mission_type)

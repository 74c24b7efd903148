"""The MAVLink wire both sides speak: MAVLink 2, the ardupilotmega dialect (a superset of common), one codec per link.

Message classes and constants come from this one generated dialect, whatever the `MAVLINK20` / `MAVLINK_DIALECT`
environment variables say.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

DIALECT = "ardupilotmega"
AUTOPILOT_COMPONENT_ID = mavlink.MAV_COMP_ID_AUTOPILOT1                # 1: a vehicle's autopilot
ONBOARD_COMPUTER_COMPONENT_ID = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER   # 191: the bridge
GROUND_STATION_SYSID = 255    # a ground station's system id, as MAVProxy and QGroundControl use
FLOAT32_MAX = 3.4028234663852886e38


def new_codec(sysid: int, compid: int = AUTOPILOT_COMPONENT_ID) -> mavlink.MAVLink:
    """A framer/parser for one link: packs with this sysid/compid and its own sequence numbers; bad frames
    come back from `parse_buffer` as `MAVLink_bad_data` instead of raising."""
    codec = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    codec.robust_parsing = True
    return codec


def is_bad_frame(msg: mavlink.MAVLink_message) -> bool:
    """A frame that failed to decode (CRC, length, garbage, or refused by a signed codec)."""
    return isinstance(msg, mavlink.MAVLink_bad_data)


def is_unknown_message(msg: mavlink.MAVLink_message) -> bool:
    """A well-framed message whose id this dialect does not know."""
    return isinstance(msg, mavlink.MAVLink_unknown)


def text_field(value: str | bytes) -> str:
    """A MAVLink char[] field as a str (pymavlink gives str or bytes depending on version)."""
    if isinstance(value, bytes):
        value = value.decode("ascii", errors="replace")
    return value.split("\x00", 1)[0]

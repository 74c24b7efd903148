"""The MAVLink wire of the bridge: MAVLink 2, the ardupilotmega dialect (a superset of common), one codec per link."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

BRIDGE_SYSID = 255            # a ground station's system id, as MAVProxy and QGroundControl use
BRIDGE_COMPID = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER
AUTOPILOT_COMPID = mavlink.MAV_COMP_ID_AUTOPILOT1
DIALECT = "ardupilotmega"


def new_codec() -> mavlink.MAVLink:
    """A framer/parser for one link; bad frames come back as MAVLink_bad_data instead of raising."""
    codec = mavlink.MAVLink(None, srcSystem=BRIDGE_SYSID, srcComponent=BRIDGE_COMPID)
    codec.robust_parsing = True
    return codec


def text_field(value: str | bytes) -> str:
    if isinstance(value, bytes):
        value = value.decode("ascii", errors="replace")
    return value.split("\x00", 1)[0]

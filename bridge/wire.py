"""The MAVLink wire of the bridge: the contract's (`sim.mavlink.wire`), with the bridge's own system and component
id (a ground station's)."""

from __future__ import annotations

from sim.mavlink.wire import (AUTOPILOT_COMPONENT_ID as AUTOPILOT_COMPID, DIALECT, GROUND_STATION_SYSID,
                              ONBOARD_COMPUTER_COMPONENT_ID, mavlink, new_codec as _contract_codec, text_field)

BRIDGE_SYSID = GROUND_STATION_SYSID              # 255, as MAVProxy and QGroundControl use
BRIDGE_COMPID = ONBOARD_COMPUTER_COMPONENT_ID    # MAV_COMP_ID_ONBOARD_COMPUTER

__all__ = ["AUTOPILOT_COMPID", "BRIDGE_COMPID", "BRIDGE_SYSID", "DIALECT", "mavlink", "new_codec", "text_field"]


def new_codec() -> mavlink.MAVLink:
    """A framer/parser for one link, as the bridge; bad frames come back as MAVLink_bad_data instead of raising."""
    return _contract_codec(BRIDGE_SYSID, BRIDGE_COMPID)

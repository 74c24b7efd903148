"""The MAVLink contract (floor 1.5): what the SITL (`sim.sitl`) and the bridge (`bridge`) must agree on, written once.

Imports pymavlink and the standard library only; the pure game (the rest of `sim`) never imports it.
- `wire`: the dialect, the codec factory, text fields, bad / unknown frame checks, component ids.
- `modes`: ArduPilot Copter mode numbers and PX4's custom_mode encoding.
- `masks`: SET_POSITION_TARGET_* type masks.
- `params`: the SIM_* parameters and the scenario fields they report.
- `signing`: MAVLink 2 signing: epoch, timestamps, keys, the signed codec and its policy for unsigned frames.
"""

from sim.mavlink.signing import (COUNT_AND_WARN, KEY_BYTES, REFUSE, SignedCodec, UnsignedPolicy, check_key,
                                 is_signature_refusal, is_signed_frame, signing_timestamp)
from sim.mavlink.wire import (AUTOPILOT_COMPONENT_ID, DIALECT, GROUND_STATION_SYSID, ONBOARD_COMPUTER_COMPONENT_ID,
                              is_bad_frame, is_unknown_message, mavlink, new_codec, text_field)

__all__ = ["AUTOPILOT_COMPONENT_ID", "COUNT_AND_WARN", "DIALECT", "GROUND_STATION_SYSID", "KEY_BYTES",
           "ONBOARD_COMPUTER_COMPONENT_ID", "REFUSE", "SignedCodec", "UnsignedPolicy", "check_key",
           "is_bad_frame", "is_signature_refusal", "is_signed_frame", "is_unknown_message", "mavlink", "new_codec",
           "signing_timestamp", "text_field"]

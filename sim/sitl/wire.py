"""The SITL's MAVLink wire: the contract's (`sim.mavlink.wire`), under the names `sim.sitl` modules import.

Every module in `sim.sitl` speaks MAVLink through this one import so that message classes and constants come
from a single generated dialect, whatever the `MAVLINK20` / `MAVLINK_DIALECT` environment variables say.
"""

from __future__ import annotations

from sim.mavlink.wire import (AUTOPILOT_COMPONENT_ID, FLOAT32_MAX, is_bad_frame, is_unknown_message, mavlink,
                              new_codec, text_field)

__all__ = ["AUTOPILOT_COMPONENT_ID", "FLOAT32_MAX", "is_bad_frame", "is_unknown_message", "mavlink", "new_codec",
           "text_field"]

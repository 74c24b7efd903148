"""MAVLink 2 signing on the bridge's links: the contract's signed codec (`sim.mavlink.signing`), counting and
warning about unsigned input.

With a key, every frame the bridge sends is signed (link id = the link's slot, timestamp never behind the wall
clock). Received frames: correctly signed ones are taken; unsigned ones are taken too but counted (`unsigned_rx`,
policy `COUNT_AND_WARN`), so the bridge can warn that the vehicle's telemetry is not signed (a vehicle without the
key still reports, and it refuses our commands anyway); wrongly signed or replayed ones are refused
(`bad_signature_rx`), since someone is forging the vehicle's frames.
"""

from __future__ import annotations

from bridge.wire import BRIDGE_COMPID, BRIDGE_SYSID
from sim.mavlink.signing import COUNT_AND_WARN, SignedCodec


class SigningCodec(SignedCodec):
    """The bridge's signed codec of one link (its own streams' timestamps)."""

    def __init__(self, key: bytes, link_id: int, counters):
        super().__init__(BRIDGE_SYSID, BRIDGE_COMPID, key, link_id, counters, unsigned=COUNT_AND_WARN)

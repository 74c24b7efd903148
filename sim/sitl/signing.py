"""MAVLink 2 signing of a vehicle's links: the contract's signed codec (`sim.mavlink.signing`), refusing unsigned input.

With a 32-byte secret key (the caller reads it; nothing here touches files), every link of the vehicle signs
every frame it sends (link id = the link's number on its vehicle, mod 256) and accepts a received frame only when
it is correctly signed and fresh. Unsigned frames, MAVLink 1 included, are refused (policy `REFUSE`): nothing is
accepted unsigned. The last timestamp of every stream is shared by all links of one vehicle (ArduPilot keeps one
table for all its channels), so a signed frame recorded on one connection and replayed on another is refused as
well.

Refusals are counted in the link's counters: `unsigned` (by `sim.sitl.link`), `bad_signature` (wrong key or
altered frame), `replayed` (timestamp not newer than the stream's last, or a new stream over a minute old).
"""

from __future__ import annotations

import collections

from sim.mavlink.signing import REFUSE, SignedCodec, check_key
from sim.mavlink.wire import AUTOPILOT_COMPONENT_ID


class VehicleSigning:
    """The signing state one vehicle shares between its links: the key and the streams' last timestamps."""

    def __init__(self, key: bytes):
        self.key = check_key(key)
        self.stream_timestamps: dict[tuple[int, int, int], int] = {}
        self._next_link_id = 0

    def codec(self, sysid: int, counters: collections.Counter) -> SignedCodec:
        """A codec for a new link of this vehicle (the next link id)."""
        link_id = self._next_link_id
        self._next_link_id = (self._next_link_id + 1) % 256
        return SignedCodec(sysid, AUTOPILOT_COMPONENT_ID, self.key, link_id, counters, unsigned=REFUSE,
                           stream_timestamps=self.stream_timestamps)

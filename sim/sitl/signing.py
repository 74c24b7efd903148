"""MAVLink 2 message signing for a vehicle's links, on pymavlink's own signing (`MAVLink.signing`).

With a 32-byte secret key (the caller reads it; nothing here touches files), every link of the vehicle:
- signs every frame it sends: link id = the link's number on its vehicle (mod 256), timestamp in 10 us units
  since 2015-01-01 00:00 UTC, never behind the wall clock (MAVLink 2 signing, as ArduPilot and MAVProxy do);
- accepts a received frame only when its signature is right and its timestamp is newer than the last one seen on
  the same stream (link id, system id, component id), or, for a stream not seen yet, at most one minute behind
  the vehicle's clock (pymavlink's rule). Unsigned frames, MAVLink 1 included, are refused: nothing is accepted
  unsigned.
The last timestamp of every stream is shared by all links of one vehicle (ArduPilot keeps one table for all its
channels), so a signed frame recorded on one connection and replayed on another is refused as well.

pymavlink's `check_signature` stores a stream's timestamp before it compares the signature; `SignedCodec` puts
the old value back when the signature is wrong, so a forged frame stamped far in the future cannot lock the key
holder out.

Refusals are counted in the link's counters: `unsigned`, `bad_signature` (wrong key or altered frame), `replayed`
(timestamp not newer than the stream's last, or a new stream over a minute old).
"""

from __future__ import annotations

import collections
import time

from sim.sitl.wire import AUTOPILOT_COMPONENT_ID, mavlink

KEY_BYTES = 32
SIGNING_EPOCH_UNIX_S = 1420070400         # 2015-01-01 00:00 UTC, MAVLink 2 signing's epoch
TICKS_PER_S = 100_000                      # signing timestamps count 10 us
NEW_STREAM_MAX_AGE_TICKS = 6000 * 1000     # pymavlink: a new stream may be one minute behind


def signing_timestamp(unix_s: float | None = None) -> int:
    """A MAVLink 2 signing timestamp (10 us units since 2015-01-01 UTC) of `unix_s` (default: now)."""
    now = time.time() if unix_s is None else unix_s
    return int((max(now, SIGNING_EPOCH_UNIX_S) - SIGNING_EPOCH_UNIX_S) * TICKS_PER_S)


def check_key(key: bytes) -> bytes:
    """`key` as bytes if it is a 32-byte secret, else ValueError."""
    key = bytes(key)
    if len(key) != KEY_BYTES:
        raise ValueError(f"a MAVLink 2 signing key is {KEY_BYTES} bytes, got {len(key)}")
    return key


class _WallClockSigning(mavlink.MAVLinkSigning):
    """pymavlink's signing state whose timestamp never falls behind the wall clock (an idle link would
    otherwise send timestamps a receiver takes for a replay; MAVProxy moves its own forward every 10 s)."""

    @property
    def timestamp(self) -> int:
        return max(self._timestamp, signing_timestamp())

    @timestamp.setter
    def timestamp(self, value: int) -> None:
        self._timestamp = int(value)


class SignedCodec(mavlink.MAVLink):
    """A link's framer/parser that signs what it packs and refuses unsigned, wrongly signed and replayed frames
    (they come back from `parse_buffer` as `MAVLink_bad_data` with reason "Invalid signature")."""

    def __init__(self, sysid: int, key: bytes, link_id: int, stream_timestamps: dict,
                 counters: collections.Counter, compid: int = AUTOPILOT_COMPONENT_ID):
        super().__init__(None, srcSystem=sysid, srcComponent=compid)
        self.robust_parsing = True
        self.signing = _WallClockSigning()
        self.signing.secret_key = check_key(key)
        self.signing.sign_outgoing = True
        self.signing.link_id = link_id % 256
        self.signing.timestamp = signing_timestamp()
        self.signing.stream_timestamps = stream_timestamps   # shared by the vehicle's links
        self.signing.allow_unsigned_callback = _refuse_unsigned
        self.refusals = counters

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        stream = (msgbuf[-13], srcSystem, srcComponent)
        before = self.signing.stream_timestamps.get(stream)
        stamp = int.from_bytes(msgbuf[-12:-6], "little")
        ok = super().check_signature(msgbuf, srcSystem, srcComponent)
        if not ok:
            if before is None:
                self.signing.stream_timestamps.pop(stream, None)
                stale = stamp + NEW_STREAM_MAX_AGE_TICKS < self.signing.timestamp
            else:
                self.signing.stream_timestamps[stream] = before
                stale = stamp <= before
            self.refusals["replayed" if stale else "bad_signature"] += 1
        return ok


def _refuse_unsigned(mav, msg_id: int) -> bool:
    """pymavlink asks this for unsigned frames and after a failed check: nothing is accepted unsigned."""
    return False


def is_signature_refusal(msg) -> bool:
    """A frame `SignedCodec` refused (unsigned, wrongly signed or replayed)."""
    return isinstance(msg, mavlink.MAVLink_bad_data) and msg.reason == "Invalid signature"


def is_signed_frame(data: bytes | bytearray) -> bool:
    """Whether a raw frame carries a MAVLink 2 signature block (incompat flag SIGNED)."""
    return (len(data) > 2 and data[0] == mavlink.PROTOCOL_MARKER_V2
            and bool(data[2] & mavlink.MAVLINK_IFLAG_SIGNED))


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
        return SignedCodec(sysid, self.key, link_id, self.stream_timestamps, counters)

"""MAVLink 2 message signing, on pymavlink's own signing state (`MAVLink.signing`), for both sides of the link.

With a 32-byte secret key, a `SignedCodec`:
- signs every frame it sends: link id = the link's number (mod 256), timestamp in 10 us units since
  2015-01-01 00:00 UTC, never behind the wall clock (MAVLink 2 signing, as ArduPilot and MAVProxy do);
- accepts a received signed frame only when its signature is right and its timestamp is newer than the last one
  seen on the same stream (link id, system id, component id), or, for a stream not seen yet, at most one minute
  behind the codec's clock (pymavlink's rule). Wrongly signed and replayed frames are refused and counted;
- treats a frame without a signature (MAVLink 1 included) by its `UnsignedPolicy`: `REFUSE` (the SITL: nothing is
  accepted unsigned) or `COUNT_AND_WARN` (the bridge: a vehicle without the key still reports, it is counted so the
  bridge can warn, and the vehicle refuses our commands anyway).
Refused frames come back from `parse_buffer` as `MAVLink_bad_data` with reason "Invalid signature".

pymavlink's `check_signature` stores a stream's timestamp before it compares the signature; `SignedCodec` puts
the old value back when the signature is wrong, so a forged frame stamped far in the future cannot lock the key
holder out.
"""

from __future__ import annotations

import collections
import time
from dataclasses import dataclass

from sim.mavlink.keys import KEY_BYTES  # noqa: F401  (re-exported: the contract's one key size)
from sim.mavlink.wire import mavlink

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


class WallClockSigning(mavlink.MAVLinkSigning):
    """pymavlink's signing state whose timestamp never falls behind the wall clock (an idle link would
    otherwise send timestamps a receiver takes for a replay; MAVProxy moves its own forward every 10 s)."""

    @property
    def timestamp(self) -> int:
        return max(self._timestamp, signing_timestamp())

    @timestamp.setter
    def timestamp(self, value: int) -> None:
        self._timestamp = int(value)


@dataclass(frozen=True)
class UnsignedPolicy:
    """What a signed codec does with a received frame that carries no signature, and the counters it keeps."""

    name: str
    accept_unsigned: bool
    unsigned_counter: str | None     # accepted unsigned frames (a refused one is a refusal for the caller to count)
    bad_signature_counter: str       # wrong key or altered frame
    replayed_counter: str            # timestamp not newer than the stream's last, or a new stream over a minute old


REFUSE = UnsignedPolicy("refuse", False, None, "bad_signature", "replayed")
COUNT_AND_WARN = UnsignedPolicy("count and warn", True, "unsigned_rx", "bad_signature_rx", "bad_signature_rx")


class SignedCodec(mavlink.MAVLink):
    """A link's framer/parser that signs what it packs and checks what it parses (module docstring).

    `stream_timestamps`: the streams' last timestamps, to share between the links of one vehicle (ArduPilot keeps
    one table for all its channels, so a frame recorded on one connection is refused on another); None: this
    codec's own. `counters` receives the refusals (and the accepted unsigned frames) under the policy's names."""

    def __init__(self, sysid: int, compid: int, key: bytes, link_id: int, counters: collections.Counter,
                 unsigned: UnsignedPolicy = REFUSE, stream_timestamps: dict | None = None):
        super().__init__(None, srcSystem=sysid, srcComponent=compid)
        self.robust_parsing = True
        self.signing = WallClockSigning()
        self.signing.secret_key = check_key(key)
        self.signing.sign_outgoing = True
        self.signing.link_id = link_id % 256
        self.signing.timestamp = signing_timestamp()
        if stream_timestamps is not None:
            self.signing.stream_timestamps = stream_timestamps
        self.signing.allow_unsigned_callback = self._allow_unsigned
        self.policy = unsigned
        self.counters = counters
        self._failed = False

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        stream = (msgbuf[-13], srcSystem, srcComponent)
        before = self.signing.stream_timestamps.get(stream)
        stamp = int.from_bytes(msgbuf[-12:-6], "little")
        ok = super().check_signature(msgbuf, srcSystem, srcComponent)
        if not ok:                   # a forged frame must not move the stream's clock (pymavlink stores it first)
            if before is None:
                self.signing.stream_timestamps.pop(stream, None)
                stale = stamp + NEW_STREAM_MAX_AGE_TICKS < self.signing.timestamp
            else:
                self.signing.stream_timestamps[stream] = before
                stale = stamp <= before
            self.counters[self.policy.replayed_counter if stale else self.policy.bad_signature_counter] += 1
            self._failed = True
        return ok

    def _allow_unsigned(self, mav, msg_id: int) -> bool:
        """pymavlink asks this for unsigned frames and after a failed check (which is refused)."""
        if self._failed:
            self._failed = False
            return False
        if not self.policy.accept_unsigned:
            return False
        if self.policy.unsigned_counter is not None:
            self.counters[self.policy.unsigned_counter] += 1
        return True


def is_signature_refusal(msg) -> bool:
    """A frame a `SignedCodec` refused (unsigned under REFUSE, wrongly signed or replayed)."""
    return isinstance(msg, mavlink.MAVLink_bad_data) and msg.reason == "Invalid signature"


def is_signed_frame(data: bytes | bytearray) -> bool:
    """Whether a raw frame carries a MAVLink 2 signature block (incompat flag SIGNED)."""
    return (len(data) > 2 and data[0] == mavlink.PROTOCOL_MARKER_V2
            and bool(data[2] & mavlink.MAVLINK_IFLAG_SIGNED))

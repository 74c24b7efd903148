"""MAVLink 2 signing on the bridge's links (pymavlink's own `MAVLink.signing`).

With a key, every frame the bridge sends is signed (link id = the link's slot, timestamp in 10 us units since
2015-01-01 UTC, never behind the wall clock). Received frames: correctly signed ones are taken; unsigned ones are
taken too but counted (`unsigned_rx`), so the bridge can warn that the vehicle's telemetry is not signed (a vehicle
without the key still reports, and it refuses our commands anyway); wrongly signed or replayed ones are refused
(`bad_signature_rx`), since someone is forging the vehicle's frames.
"""

from __future__ import annotations

import time

from bridge.wire import BRIDGE_COMPID, BRIDGE_SYSID, mavlink

SIGNING_EPOCH_UNIX_S = 1420070400


def signing_timestamp() -> int:
    return int((max(time.time(), SIGNING_EPOCH_UNIX_S) - SIGNING_EPOCH_UNIX_S) * 100_000)


class _Signing(mavlink.MAVLinkSigning):
    @property
    def timestamp(self) -> int:
        return max(self._timestamp, signing_timestamp())

    @timestamp.setter
    def timestamp(self, value: int) -> None:
        self._timestamp = int(value)


class SigningCodec(mavlink.MAVLink):
    def __init__(self, key: bytes, link_id: int, counters):
        super().__init__(None, srcSystem=BRIDGE_SYSID, srcComponent=BRIDGE_COMPID)
        self.robust_parsing = True
        self.signing = _Signing()
        s = self.signing
        s.secret_key, s.sign_outgoing, s.link_id = bytes(key), True, link_id % 256
        s.timestamp = signing_timestamp()
        s.allow_unsigned_callback = self._allow_unsigned
        self.counters = counters
        self._failed = False

    def check_signature(self, msgbuf, srcSystem, srcComponent) -> bool:
        stream = (msgbuf[-13], srcSystem, srcComponent)
        before = self.signing.stream_timestamps.get(stream)
        ok = super().check_signature(msgbuf, srcSystem, srcComponent)
        if not ok:                   # a forged frame must not move the stream's clock (pymavlink stores it first)
            if before is None:
                self.signing.stream_timestamps.pop(stream, None)
            else:
                self.signing.stream_timestamps[stream] = before
            self.counters["bad_signature_rx"] += 1
            self._failed = True
        return ok

    def _allow_unsigned(self, mav, msg_id: int) -> bool:
        if self._failed:             # called after a failed check: refuse
            self._failed = False
            return False
        self.counters["unsigned_rx"] += 1
        return True

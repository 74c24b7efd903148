"""A test client that signs with pymavlink's own signing state (as any pymavlink ground station does)."""

from __future__ import annotations

from sim.mavlink.signing import signing_timestamp
from tests.sitl.client import Client


def signed_client(endpoint: str, key: bytes | None, sysid: int = 255, link_id: int = 0) -> Client:
    """A Client whose codec signs everything it sends with `key` (None: unsigned) and checks what it gets."""
    c = Client(endpoint, sysid=sysid)
    if key is not None:
        s = c.codec.signing
        s.secret_key, s.sign_outgoing, s.link_id, s.timestamp = key, True, link_id, signing_timestamp()
    return c

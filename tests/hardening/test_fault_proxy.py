"""The lossy, delaying, reordering MAVLink relay, over real sockets to a real SITL."""

from __future__ import annotations

import time

import pytest

from swarm.faults.proxy import FaultProxy, LinkFaults
from sim.sitl.wire import mavlink as M
from tests.hardening.signing_client import signed_client
from tests.sitl.client import Client


def timesync_round(client: Client, n: int, gap_s: float = 0.0) -> list[int]:
    """Send n TIMESYNC requests (ts1 = 1..n); the ts1 of the replies in arrival order."""
    for k in range(1, n + 1):
        client.send(M.MAVLink_timesync_message(0, k))
        if gap_s:
            time.sleep(gap_s)
    got, deadline = [], time.monotonic() + 2.0
    while time.monotonic() < deadline:
        try:
            got.append(client.recv("TIMESYNC", lambda m: m.tc1 != 0, timeout_s=0.3).ts1)
        except TimeoutError:
            break
    return got


def test_loss_drops_about_that_share_of_frames_each_way(serve):
    sitl = serve(n_pursuers=1, speedup=5)
    with FaultProxy([sitl.endpoints[0]["tcp"]], LinkFaults(loss=0.3), seed=1) as proxy:
        got = timesync_round(Client(proxy.urls[0]), 600)
    c = proxy.counters
    for direction in ("to_vehicle", "from_vehicle"):
        share = c[f"{direction}_dropped"] / c[f"{direction}_frames"]
        assert 0.22 < share < 0.38, (direction, dict(c))
    assert 0.4 * 600 < len(got) < 0.6 * 600          # both ways: 0.7 * 0.7 = 0.49 of the round trips
    assert sitl.stats().get("bad_frame", 0) == 0      # whole frames dropped, never a broken one


def test_delay_and_jitter_delay_and_reorder_frames(serve):
    sitl = serve(n_pursuers=1, speedup=5)
    with FaultProxy([sitl.endpoints[0]["tcp"]], LinkFaults(delay_s=0.1), seed=2) as proxy:
        client = Client(proxy.urls[0])
        client.recv("HEARTBEAT")
        start = time.monotonic()
        client.send(M.MAVLink_timesync_message(0, 77))
        client.recv("TIMESYNC", lambda m: m.ts1 == 77)
        assert time.monotonic() - start >= 0.2         # 0.1 s each way
    with FaultProxy([sitl.endpoints[0]["tcp"]], LinkFaults(jitter_s=0.05), seed=3) as proxy:
        got = timesync_round(Client(proxy.urls[0]), 100, gap_s=0.002)
    assert sorted(got) == list(range(1, 101)) and got != sorted(got)
    assert proxy.counters["to_vehicle_reordered"] > 0


def test_signed_frames_pass_intact_and_cut_closes_the_link(serve, key):
    sitl = serve(n_pursuers=1, speedup=5, signing_key=key)
    with FaultProxy([sitl.endpoints[0]["tcp"]], LinkFaults(delay_s=0.01, jitter_s=0.01), seed=4) as proxy:
        client = signed_client(proxy.urls[0], key)
        assert client.arm() == M.MAV_RESULT_ACCEPTED and sitl.vehicles[0].armed
        assert client.recv("HEARTBEAT").get_signed()
        proxy.cut(0)
        with pytest.raises(ConnectionError):
            client.recv("STATUSTEXT", lambda m: False, timeout_s=2.0)
    assert sitl.stats().get("bad_signature", 0) == 0 and sitl.stats().get("replayed", 0) == 0


def test_bad_faults_are_refused():
    with pytest.raises(ValueError):
        LinkFaults(loss=1.5)
    with pytest.raises(ValueError):
        FaultProxy(["udpin:127.0.0.1:1"])

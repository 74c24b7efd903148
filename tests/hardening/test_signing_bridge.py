"""The bridge with MAVLink 2 signing against the SITL: signed flight works; without the right key nothing flies."""

from __future__ import annotations

import pytest

from bridge.errors import BridgeError
from bridge.session import Bridge, BridgeOptions, bridge_record
from policies.scripted import pursuers
from swarm.cli import main


def fly(cfg, sitl, key, steps=20, lines=None, **options):
    bridge = Bridge(cfg, pursuers, BridgeOptions([e["tcp"] for e in sitl.endpoints], arm=True, sync=True,
                                                 connect_timeout_s=2.0, signing_key=key, **options),
                    say=(lines.append if lines is not None else lambda s: None))
    return bridge.fly(should_stop=lambda: sitl.stats().get("steps", 0) >= steps)


def test_a_signed_bridge_flies_a_signed_sitl(serve, cfg, key):
    sitl = serve(n_pursuers=3, lockstep=True, speedup=50, signing_key=key)
    lines = []
    report = fly(cfg, sitl, key, lines=lines)
    stats = sitl.stats()
    assert report.control.ended == "stopped" and not report.control.lost
    assert stats.get("setpoint", 0) >= 3 * 15 and stats.get("steps", 0) >= 20
    assert stats.get("unsigned", 0) == 0 and stats.get("bad_signature", 0) == 0 and stats.get("replayed", 0) == 0
    assert not any("unsigned telemetry" in line for line in lines)


def test_a_bridge_with_another_key_refuses_the_vehicles_and_commands_nothing(serve, cfg, key):
    """(A bridge with no key is any unsigned client: refused by the SITL, see test_signing.py.)"""
    sitl = serve(n_pursuers=3, lockstep=True, speedup=50, signing_key=key)
    bridge = Bridge(cfg, pursuers, BridgeOptions([e["tcp"] for e in sitl.endpoints], arm=True, sync=True,
                                                 connect_timeout_s=1.0, signing_key=bytes(32)), say=lambda s: None)
    with pytest.raises(BridgeError, match="HEARTBEAT|answer"):
        bridge.fly()
    assert all(lk.counters["bad_signature_rx"] > 0 for lk in bridge.link.links)
    assert not any(v.armed or v.mode.value == "GUIDED" for v in sitl.vehicles)
    assert sitl.stats().get("rx", 0) == 0 or sitl.stats().get("bad_signature", 0) > 0


def test_a_signed_bridge_warns_about_unsigned_telemetry(serve, cfg, key):
    sitl = serve(n_pursuers=3, lockstep=True, speedup=50)
    lines = []
    report = fly(cfg, sitl, key, lines=lines)
    assert report.control.ended == "stopped"
    assert any("unsigned telemetry" in line for line in lines), lines


def test_the_key_stays_out_of_the_run_log_record(key):
    record = bridge_record(BridgeOptions(["tcp:127.0.0.1:1"], signing_key=key), [1], 0.5)
    assert key.hex() not in str(record) and "signing_key" not in record["options"]
    assert "signing_key" not in repr(BridgeOptions(["tcp:127.0.0.1:1"], signing_key=key))


def test_swarm_fly_signs_its_own_sitl(capsys):
    assert main(["fly", "--sitl", "3", "--lockstep", "--arm", "--signing-passphrase", "pw", "--duration", "2",
                 "--no-log", "--policy", "scripted"]) == 0
    out = capsys.readouterr().out
    assert "signing on" in out and "vehicles lost: none" in out, out

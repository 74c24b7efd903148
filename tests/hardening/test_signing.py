"""MAVLink 2 signing in the SITL, over real sockets: only correctly signed, fresh frames command a vehicle."""

from __future__ import annotations

import math
import os
import time

import pytest

from sim.sitl.server import Sitl, SitlError, SitlOptions
from sim.sitl.wire import mavlink as M
from tests.hardening.signing_client import signed_client

os.environ.setdefault("MAVLINK20", "1")


def setpoint(sysid=1, vn=2.0, ve=0.0, yaw=0.0):
    return M.MAVLink_set_position_target_local_ned_message(0, sysid, 1, M.MAV_FRAME_LOCAL_NED, 0x09C7,
                                                           0, 0, 0, vn, ve, 0, 0, 0, 0, yaw, 0)


def counts(sitl, *names):
    stats = sitl.stats()
    return {n: stats.get(n, 0) for n in names}


def wait_for(cond, timeout_s=5.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.02)
    return False


def test_unsigned_and_wrongly_signed_input_is_refused_and_counted_while_signed_flies(serve, key, other_key):
    # Lockstep with a long timeout: the world steps only when an accepted setpoint arrives.
    sitl = serve(n_pursuers=1, lockstep=True, lockstep_timeout_s=60.0, speedup=20, signing_key=key)
    good = signed_client(sitl.endpoints[0]["tcp"], key)
    plain = signed_client(sitl.endpoints[0]["tcp"], None, sysid=254)
    forger = signed_client(sitl.endpoints[0]["tcp"], other_key, sysid=253)
    assert good.recv("HEARTBEAT").get_signed()                 # the vehicle signs what it sends

    for c in (plain, forger):                                  # commands without the key change nothing
        c.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
        c.send(M.MAVLink_set_mode_message(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4))
    assert wait_for(lambda: counts(sitl, "unsigned", "bad_signature") == {"unsigned": 2, "bad_signature": 2})
    v = sitl.vehicles[0]
    assert not v.armed and v.mode.value == "STABILIZE"
    with pytest.raises(TimeoutError):
        plain.recv("COMMAND_ACK", timeout_s=0.3)

    assert good.arm() == M.MAV_RESULT_ACCEPTED and good.set_mode_guided() == M.MAV_RESULT_ACCEPTED
    assert wait_for(lambda: sitl.episode.started)
    steps0, pos0 = sitl.stats().get("steps", 0), sitl.world().pos_m[0, 0].copy()

    for _ in range(5):                                         # refused setpoints: no world step, no motion
        plain.send(setpoint())
        forger.send(setpoint())
    assert wait_for(lambda: counts(sitl, "unsigned", "bad_signature") == {"unsigned": 7, "bad_signature": 7})
    time.sleep(0.2)
    assert sitl.stats().get("steps", 0) == steps0 and v.setpoint is None
    assert (sitl.world().pos_m[0, 0] == pos0).all()

    heading = float(sitl.world().heading_rad[0, 0])            # ENU, counter-clockwise from east
    yaw_ned = math.pi / 2 - heading
    for k in range(5):                                         # signed setpoints fly: on along the heading
        good.send(setpoint(vn=2.5 * math.cos(yaw_ned), ve=2.5 * math.sin(yaw_ned), yaw=yaw_ned))
        assert wait_for(lambda: sitl.stats().get("steps", 0) >= steps0 + k + 1)
    assert sitl.stats().get("setpoint", 0) == 5 and v.setpoint is not None
    moved = sitl.world().pos_m[0, 0] - pos0
    assert moved @ [math.cos(heading), math.sin(heading)] > 1.0
    assert counts(sitl, "unsigned", "bad_signature", "replayed") == {"unsigned": 7, "bad_signature": 7,
                                                                     "replayed": 0}
    for c in (good, plain, forger):
        c.close()


def test_a_replayed_signed_frame_is_refused_on_the_same_and_on_a_new_link(serve, key):
    sitl = serve(n_pursuers=1, speedup=5, signing_key=key)
    good = signed_client(sitl.endpoints[0]["tcp"], key)
    assert good.arm() == M.MAV_RESULT_ACCEPTED
    disarm = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)
    frame = disarm.pack(good.codec)                            # one signed frame, recorded
    good.send_raw(frame)
    assert good.recv("COMMAND_ACK").result == M.MAV_RESULT_ACCEPTED and not sitl.vehicles[0].armed
    assert good.arm() == M.MAV_RESULT_ACCEPTED

    good.send_raw(frame)                                       # replayed on the same connection
    eavesdropper = signed_client(sitl.endpoints[0]["tcp"], None, sysid=250)
    eavesdropper.send_raw(frame)                               # and on a new one
    assert wait_for(lambda: sitl.stats().get("replayed", 0) == 2)
    assert sitl.vehicles[0].armed
    with pytest.raises(TimeoutError):
        good.recv("COMMAND_ACK", timeout_s=0.3)

    # A forged frame stamped a year ahead must not push the stream's clock forward and lock the key holder out.
    forged = bytearray(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0,
                                                      0).pack(good.codec))
    future = int.from_bytes(forged[-12:-6], "little") + 365 * 86400 * 100_000
    forged[-12:-6] = future.to_bytes(6, "little")
    eavesdropper.send_raw(bytes(forged))
    assert wait_for(lambda: sitl.stats().get("bad_signature", 0) == 1)
    assert sitl.vehicles[0].armed
    assert good.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == M.MAV_RESULT_ACCEPTED
    assert not sitl.vehicles[0].armed
    good.close()
    eavesdropper.close()


def test_a_pymavlink_ground_station_with_the_key_commands_the_vehicle(serve, key):
    from pymavlink import mavutil

    sitl = serve(n_pursuers=2, speedup=5, signing_key=key)
    gcs = mavutil.mavlink_connection(sitl.endpoints[1]["tcp"], source_system=255, source_component=190)
    try:
        gcs.setup_signing(key, sign_outgoing=True)
        hb = gcs.wait_heartbeat(timeout=5)
        assert hb is not None and hb.get_signed() and hb.get_srcSystem() == 2
        gcs.mav.command_long_send(2, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        ack = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
        assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED and ack.get_signed()
        gcs.set_mode("GUIDED")
        assert wait_for(lambda: sitl.vehicles[1].mode.value == "GUIDED")
        assert sitl.vehicles[1].armed
    finally:
        gcs.close()


def test_non_loopback_needs_a_key_or_an_explicit_flag(cfg, key):
    from policies.scripted import evader

    with pytest.raises(SitlError, match="signing key"):
        Sitl(cfg, SitlOptions(host="0.0.0.0", tcp_base_port=0), evader)
    with pytest.raises(SitlError, match="32 bytes"):
        Sitl(cfg, SitlOptions(tcp_base_port=0, signing_key=b"short"), evader)
    Sitl(cfg, SitlOptions(host="0.0.0.0", tcp_base_port=0, signing_key=key), evader).close()
    Sitl(cfg, SitlOptions(host="0.0.0.0", tcp_base_port=0, insecure_bind=True), evader).close()

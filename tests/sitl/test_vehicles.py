"""Over real sockets: identity, streams, arming, modes, GUIDED setpoints through the kinematics, fence, rally,
parameters, the enemy's ADS-B track, several clients, timeouts, PX4, UDP and bad input."""

import math
import socket
import time

import numpy as np
import pytest

from policies.scripted import evader
from sim.sitl.modes import Flavor
from sim.step import step
from sim.sitl.wire import mavlink as M
from sim.sitl.wire import new_codec
from tests.sitl.client import Client


def connect(sitl, i=0):
    return Client(sitl.endpoints[i]["tcp"])


def test_identity_and_quiet_until_asked(serve):
    sitl = serve(speedup=10)
    c = connect(sitl)
    hb = c.recv("HEARTBEAT")
    assert (hb.type, hb.autopilot, hb.custom_mode) == (M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0)
    assert hb.system_status == M.MAV_STATE_STANDBY and hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    time.sleep(0.5)
    c.drain()
    assert set(c.latest) <= {"HEARTBEAT", "ADSB_VEHICLE"}     # ADS-B comes at the ADSB_RATE parameter
    assert connect(sitl, 2).recv("HEARTBEAT").get_srcSystem() == 3


def test_arm_guided_heartbeat_and_two_clients(serve):
    sitl = serve(speedup=10)
    a, b = connect(sitl), connect(sitl)
    assert a.arm() == M.MAV_RESULT_ACCEPTED
    assert a.set_mode_guided() == M.MAV_RESULT_ACCEPTED
    hb = b.recv("HEARTBEAT", lambda m: m.custom_mode == 4)          # the other client sees it too
    assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED and hb.base_mode & M.MAV_MODE_FLAG_GUIDED_ENABLED
    assert hb.system_status == M.MAV_STATE_ACTIVE
    assert a.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 30) == M.MAV_RESULT_ACCEPTED
    assert a.command(M.MAV_CMD_DO_SET_MODE, 1, 99) == M.MAV_RESULT_UNSUPPORTED
    assert a.command(M.MAV_CMD_DO_FLIGHTTERMINATION, 1) == M.MAV_RESULT_UNSUPPORTED
    a.send(M.MAVLink_set_mode_message(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5))          # LOITER
    assert a.recv("COMMAND_ACK", lambda m: m.command == M.MAVLINK_MSG_ID_SET_MODE).result == M.MAV_RESULT_ACCEPTED
    assert b.recv("HEARTBEAT", lambda m: m.custom_mode == 5)


def test_guided_velocity_flies_the_kinematics(serve, cfg):
    """3 vehicles in lockstep: a client flies (a_v, rate) by sending velocity + yaw integrated from telemetry;
    every pursuer's position equals sim.step's from the same world, within 1e-3 m."""
    sitl = serve(lockstep=True, lockstep_timeout_s=3.0, speedup=20, seed=4)
    world = sitl.world_factory(0)
    clients = [connect(sitl, i) for i in range(3)]
    for i, c in enumerate(clients):
        for msg_id in (M.MAVLINK_MSG_ID_ATTITUDE, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED):
            assert c.interval(msg_id, 10, sysid=i + 1) == M.MAV_RESULT_ACCEPTED
        assert c.arm(i + 1) == M.MAV_RESULT_ACCEPTED and c.set_mode_guided(i + 1) == M.MAV_RESULT_ACCEPTED
    plan = np.array([[0.5, 0.2], [-0.3, -0.4], [1.0, 0.0]])    # (a_v, rate) per pursuer, held
    last_ms = [-1] * 3
    for k in range(12):
        for i, c in enumerate(clients):
            pos = c.recv("LOCAL_POSITION_NED", lambda m, i=i: m.z < 0 and m.time_boot_ms > last_ms[i])
            last_ms[i] = pos.time_boot_ms
            expect = world.pos_m[0, i]
            assert (pos.y, pos.x) == (pytest.approx(expect[0], abs=1e-3), pytest.approx(expect[1], abs=1e-3))
            att = c.latest["ATTITUDE"]
            v, yaw = math.hypot(pos.vx, pos.vy), att.yaw
            heading = math.pi / 2 - yaw
            v_next = np.clip(v + plan[i, 0] * cfg.dt_s, cfg.pursuer_speed_min_m_s, cfg.pursuer_speed_max_m_s)
            h_next = heading + plan[i, 1] * cfg.dt_s
            c.velocity_yaw(i + 1, v_next * math.sin(h_next), v_next * math.cos(h_next), math.pi / 2 - h_next)
        actions = np.zeros((1, world.n_agents, 2))
        actions[0, :3] = plan
        actions[0, -1] = evader(world, cfg)[0, -1]
        world, _ = step(world, actions, cfg)
    for i, c in enumerate(clients):
        pos = c.recv("LOCAL_POSITION_NED", lambda m, i=i: m.time_boot_ms > last_ms[i])
        assert math.hypot(pos.y - world.pos_m[0, i, 0], pos.x - world.pos_m[0, i, 1]) < 1e-3
    assert np.abs(sitl.world().pos_m[0] - world.pos_m[0]).max() < 1e-4      # all UAVs (float32 on the wire)
    stats = sitl.stats()
    assert stats["lockstep_timeouts"] == 0 and int(sitl.world().step[0]) == 12
    assert stats["setpoint_mask_0x09C7"] == 36 and sitl.vehicles[0].setpoint_wire == (M.MAV_FRAME_LOCAL_NED, 0x09C7)


def test_fence_rally_within_1e7_deg(serve):
    sitl = serve(speedup=10)
    c = connect(sitl)
    world, origin = sitl.world(), sitl.options.origin
    c.send(M.MAVLink_mission_request_list_message(1, 1, M.MAV_MISSION_TYPE_FENCE))
    count = c.recv("MISSION_COUNT").count
    centers = world.nfz_center_m[0][world.nfz_present[0]]
    assert count == len(centers) > 0
    for seq in range(count):
        c.send(M.MAVLink_mission_request_int_message(1, 1, seq, M.MAV_MISSION_TYPE_FENCE))
        item = c.recv("MISSION_ITEM_INT")
        lat, lon = origin.to_geodetic(centers[seq])
        assert item.command == M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION and item.seq == seq
        assert abs(item.x / 1e7 - lat) <= 1e-7 and abs(item.y / 1e7 - lon) <= 1e-7
        assert item.param1 == pytest.approx(world.nfz_radius_m[0][world.nfz_present[0]][seq], rel=1e-6)
    c.send(M.MAVLink_mission_ack_message(1, 1, 0, M.MAV_MISSION_TYPE_FENCE))
    c.send(M.MAVLink_mission_request_int_message(1, 1, count, M.MAV_MISSION_TYPE_FENCE))
    assert c.recv("MISSION_ACK").type == M.MAV_MISSION_INVALID_SEQUENCE
    c.send(M.MAVLink_mission_request_list_message(1, 1, M.MAV_MISSION_TYPE_RALLY))
    assert c.recv("MISSION_COUNT").count == 1
    c.send(M.MAVLink_mission_request_int_message(1, 1, 0, M.MAV_MISSION_TYPE_RALLY))
    rally = c.recv("MISSION_ITEM_INT")
    lat, lon = origin.to_geodetic(world.pa_center_m[0])
    assert abs(rally.x / 1e7 - lat) <= 1e-7 and abs(rally.y / 1e7 - lon) <= 1e-7
    c.send(M.MAVLink_mission_count_message(1, 1, 3, M.MAV_MISSION_TYPE_FENCE))       # upload: refused
    assert c.recv("MISSION_ACK").type == M.MAV_MISSION_DENIED


def test_params(serve):
    sitl = serve(speedup=10)
    c = connect(sitl)
    c.send(M.MAVLink_param_request_list_message(1, 1))
    n = len(sitl.vehicles[0].params)
    values = [c.recv("PARAM_VALUE") for _ in range(n)]
    assert sorted(v.param_index for v in values) == list(range(n)) and {v.param_count for v in values} == {n}
    by_name = {v.param_id: v.param_value for v in values}
    assert by_name["SIM_SPD_MAX"] == pytest.approx(2.5) and by_name["SYSID_THISMAV"] == 1
    c.send(M.MAVLink_param_set_message(1, 1, b"GUID_TIMEOUT", 1.25, M.MAV_PARAM_TYPE_REAL32))
    assert c.recv("PARAM_VALUE", lambda m: m.param_id == "GUID_TIMEOUT").param_value == 1.25
    c.send(M.MAVLink_param_set_message(1, 1, b"SIM_SPD_MAX", 9.0, M.MAV_PARAM_TYPE_REAL32))
    assert c.recv("PARAM_VALUE", lambda m: m.param_id == "SIM_SPD_MAX").param_value == pytest.approx(2.5)
    c.send(M.MAVLink_param_request_read_message(1, 1, b"GUID_TIMEOUT", -1))
    assert c.recv("PARAM_VALUE", lambda m: m.param_id == "GUID_TIMEOUT").param_value == 1.25


def test_adsb_track_of_the_enemy(serve):
    sitl = serve(speedup=10)
    c = connect(sitl, 1)
    track = c.recv("ADSB_VEHICLE")
    lat, lon = sitl.options.origin.to_geodetic(sitl.world().pos_m[0, -1])
    assert abs(track.lat / 1e7 - lat) < 2e-7 and abs(track.lon / 1e7 - lon) < 2e-7
    assert track.flags & M.ADSB_FLAGS_SIMULATED and track.ICAO_address == sitl.options.enemy_icao
    assert track.hor_velocity == 0 or track.hor_velocity == pytest.approx(200, abs=1)


def test_setpoint_timeout_holds_and_says_so(serve):
    sitl = serve(speedup=10, enemy_delay_s=0.0)
    c = connect(sitl)
    c.send(M.MAVLink_param_set_message(1, 1, b"GUID_TIMEOUT", 1.0, M.MAV_PARAM_TYPE_REAL32))
    c.recv("PARAM_VALUE")
    c.velocity_yaw(1, 2.0, 0.0, 0.0)                              # not GUIDED yet: ignored
    c.arm(), c.set_mode_guided()
    c.velocity_yaw(1, 2.0, 0.0, 0.0)
    c.recv("STATUSTEXT", lambda m: "timeout" in m.text, timeout_s=5)
    stats = sitl.stats()
    assert stats["setpoint_ignored_mode"] == 1 and stats["setpoint"] == 1
    assert sitl.vehicles[0].mode.value == "GUIDED" and sitl.vehicles[0].timed_out


def test_bad_input_counted_state_unchanged(serve):
    sitl = serve(speedup=10)
    c = connect(sitl)
    c.recv("HEARTBEAT")
    c.send(M.MAVLink_command_long_message(7, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    c.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, float("nan"), 0, 0, 0, 0, 0, 0))
    assert c.recv("COMMAND_ACK").result == M.MAV_RESULT_DENIED
    c.send(M.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 0x09C7, 0, 0, 0, float("nan"), 0, 0, 0, 0, 0,
                                                           0, 0))
    c.send(M.MAVLink_param_set_message(1, 1, b"GUID_TIMEOUT", float("inf"), M.MAV_PARAM_TYPE_REAL32))
    c.recv("PARAM_VALUE")
    good = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    frame = bytearray(good.pack(c.codec))
    frame[-1] ^= 0xFF                                                   # wrong CRC
    c.send_raw(bytes(frame))
    unknown = bytearray(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(c.codec))
    unknown[7:10] = b"\x77\x77\x01"                                      # message id 0x017777: unknown
    c.send_raw(bytes(unknown))
    c.send_raw(bytes(range(256)) * 4 + bytes(600))                       # noise, then enough to resync
    c.drain()
    c.send(M.MAVLink_param_request_read_message(1, 1, b"GUID_TIMEOUT", -1))  # a round trip: all of it was read
    assert c.recv("PARAM_VALUE").param_value == 3.0
    hb = c.recv("HEARTBEAT", timeout_s=3)                                  # still alive and unchanged
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED and hb.custom_mode == 0
    stats = sitl.stats()
    assert stats["bad_frame"] >= 2 and stats["unknown_message"] + stats["bad_frame"] >= 3
    assert stats["other_target"] == 1 and stats["bad_setpoint"] == 1 and stats["refused_command"] >= 1
    assert stats["refused_param_set"] == 1
    v = sitl.vehicles[0]
    assert not v.armed and v.setpoint is None and v.params.get("GUID_TIMEOUT") == 3.0
    assert c.arm() == M.MAV_RESULT_ACCEPTED                                # the link still works


def test_px4_offboard_sequence(serve):
    # speedup 2: the rule's 0.5 s simulated gap is 250 ms of wall time, so a loaded machine (a slow send, a late
    # command) does not break the stream; at speedup 10 it was 50 ms and failed under load
    sitl = serve(speedup=2, flavor=Flavor.PX4)
    c = connect(sitl)
    assert c.recv("HEARTBEAT").autopilot == M.MAV_AUTOPILOT_PX4
    offboard = lambda: c.command(M.MAV_CMD_DO_SET_MODE, 1, 6, 0)          # noqa: E731
    assert offboard() == M.MAV_RESULT_DENIED                               # no setpoint stream yet
    c.arm()
    for _ in range(40):                                                   # 50 Hz wall = 25 Hz sim, 1.6 s sim
        c.velocity_yaw(1, 1.0, 0.0, 0.0)
        time.sleep(0.02)
    assert offboard() == M.MAV_RESULT_ACCEPTED
    hb = c.recv("HEARTBEAT", lambda m: m.custom_mode == 6 << 16)
    assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED


def test_udp_streams_and_takes_commands(serve):
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.settimeout(5)
    port = listener.getsockname()[1]
    sitl = serve(speedup=10, udp=True, udp_base_port=port, udp_local_base_port=0, n_pursuers=1)
    codec = new_codec(255, 190)
    seen, sitl_addr = set(), None
    deadline = time.monotonic() + 5
    while "GLOBAL_POSITION_INT" not in seen and time.monotonic() < deadline:
        data, sitl_addr = listener.recvfrom(65536)
        seen |= {m.get_type() for m in codec.parse_buffer(data) or ()}
    assert {"HEARTBEAT", "GLOBAL_POSITION_INT"} <= seen
    listener.sendto(M.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(codec), sitl_addr)
    while True:
        data, _ = listener.recvfrom(65536)
        acks = [m for m in codec.parse_buffer(data) or () if m.get_type() == "COMMAND_ACK"]
        if acks:
            assert acks[0].result == M.MAV_RESULT_ACCEPTED
            break
    listener.close()


def test_requests_time_and_versions(serve):
    sitl = serve(lockstep=True, speedup=20)
    c = connect(sitl)
    c.send(M.MAVLink_request_data_stream_message(1, 1, M.MAV_DATA_STREAM_POSITION, 4, 1))
    first = c.recv("GLOBAL_POSITION_INT")
    second = c.recv("GLOBAL_POSITION_INT", lambda m: m.time_boot_ms > first.time_boot_ms)
    assert (second.time_boot_ms - first.time_boot_ms) % 500 == 0      # lockstep: simulated time moves by dt
    assert c.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == M.MAV_RESULT_ACCEPTED
    assert c.recv("AUTOPILOT_VERSION").capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    assert c.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION) == M.MAV_RESULT_ACCEPTED
    home = c.recv("HOME_POSITION")
    assert (home.y, home.x) == (pytest.approx(sitl.world().pos_m[0, 0, 0], abs=1e-3),
                                pytest.approx(sitl.world().pos_m[0, 0, 1], abs=1e-3))
    assert c.command(M.MAV_CMD_REQUEST_MESSAGE, 9999) == M.MAV_RESULT_DENIED
    assert c.command(M.MAV_CMD_GET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED) == M.MAV_RESULT_ACCEPTED
    assert c.recv("MESSAGE_INTERVAL").interval_us == 250_000
    c.send(M.MAVLink_timesync_message(0, 12345))
    sync = c.recv("TIMESYNC")
    assert sync.ts1 == 12345 and sync.tc1 // 1000 // 1000 >= second.time_boot_ms
    assert c.interval(M.MAVLINK_MSG_ID_SYSTEM_TIME, 10) == M.MAV_RESULT_ACCEPTED
    st = c.recv("SYSTEM_TIME")
    assert st.time_unix_usec == sitl.vehicles[0].unix_start_us + st.time_boot_ms * 1000


def test_forced_disarm_in_flight_loses_the_vehicle(serve):
    sitl = serve(speedup=20, enemy_delay_s=0.0)
    c = connect(sitl)
    c.arm()
    c.recv("STATUSTEXT", lambda m: "started" in m.text)
    time.sleep(0.1)
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == M.MAV_RESULT_DENIED       # flying
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196) == M.MAV_RESULT_ACCEPTED
    c.recv("STATUSTEXT", lambda m: "lost" in m.text)
    assert not sitl.world().alive[0, 0] and sitl.world().alive[0, 1]
    assert c.recv("HEARTBEAT", lambda m: m.system_status == M.MAV_STATE_FLIGHT_TERMINATION)


def test_lockstep_silent_client_cannot_stall(serve):
    sitl = serve(lockstep=True, lockstep_timeout_s=0.05, speedup=50, n_pursuers=1)
    c = connect(sitl)
    c.arm(), c.set_mode_guided()
    c.recv("STATUSTEXT", lambda m: "started" in m.text)
    c.velocity_yaw(1, 1.0, 0.0, 0.0)                    # one setpoint, then silence
    deadline = time.monotonic() + 5
    while int(sitl.world().step[0]) < 8 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert int(sitl.world().step[0]) >= 8 and sitl.stats()["lockstep_timeouts"] >= 5


def test_silenced_vehicle_goes_quiet_and_comes_back(serve):
    sitl = serve(speedup=10)
    c = connect(sitl, 1)
    c.recv("HEARTBEAT")
    sitl.silence(2)
    time.sleep(0.2)
    c.drain()
    c.latest.clear()
    c.send(M.MAVLink_command_long_message(2, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    time.sleep(1.3)
    c.drain()
    assert "HEARTBEAT" not in c.latest and "COMMAND_ACK" not in c.latest and not sitl.vehicles[1].armed
    sitl.silence(2, False)
    assert c.recv("HEARTBEAT", timeout_s=3).get_srcSystem() == 2
    c.velocity_yaw(2, 1.0, 0.0, 0.0)                      # not GUIDED: ignored, but the mask is not recorded
    assert sitl.vehicles[1].setpoint_wire is None

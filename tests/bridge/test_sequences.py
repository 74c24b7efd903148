"""The ArduPilot and the PX4 sequences on the wire, against the SITL announcing itself as either: commands, modes
and setpoint masks as sent (read back from the run log's raw to_vehicle frames)."""

from __future__ import annotations

import pytest
from mcap.reader import make_reader

from bridge.session import Bridge, BridgeOptions
from bridge.setpoints import SetpointMode
from logs.runlog import RunLog
from sim.config import ScenarioConfig
from sim.sitl.modes import Flavor, FlightMode
from sim.sitl.wire import mavlink as M, new_codec
from tests.bridge.policies import circling


def sent_frames(path, sysid: int) -> list:
    codec, out = new_codec(255), []
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=[f"/mavlink/{sysid}/to_vehicle"]):
            out += [m for m in codec.parse_buffer(message.data) or () if m.get_type() != "BAD_DATA"]
    return out


@pytest.mark.parametrize("flavor, mode", [(Flavor.ARDUPILOT, "velocity"), (Flavor.PX4, "acceleration")])
def test_sequence_on_the_wire(serve, tmp_path, flavor, mode):
    cfg = ScenarioConfig(n_nfz=0, time_limit_s=1e5)
    sitl = serve(circling, scenario=cfg, n_pursuers=2, lockstep=True, speedup=50, flavor=flavor)
    log = RunLog.open(tmp_path / "run.mcap", {"command": "test"}, cfg=cfg)
    bridge = Bridge(cfg, circling, BridgeOptions([e["tcp"] for e in sitl.endpoints], mode=SetpointMode(mode),
                                                 arm=True, sync=True, duration_s=1.5), log=log, say=lambda s: None)
    report = bridge.fly().control
    log.close()
    assert report.ticks > 5 and not report.lost
    assert all(v.mode is FlightMode.LOITER for v in sitl.vehicles)          # held at the end
    frames = sent_frames(tmp_path / "run.mcap", 1)
    commands = [(m.command, m.param1, m.param2, m.param3) for m in frames if m.get_type() == "COMMAND_LONG"]
    order = [c[0] for c in commands]
    arm = order.index(M.MAV_CMD_COMPONENT_ARM_DISARM)
    modes = [(k, c) for k, c in enumerate(commands) if c[0] == M.MAV_CMD_DO_SET_MODE]
    guided_at, guided = modes[0]
    setpoints = [(k, m) for k, m in enumerate(frames) if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
    assert commands[arm][1] == 1.0 and all(c[0] != M.MAV_CMD_COMPONENT_ARM_DISARM or c[1] == 1.0 for c in commands)
    if flavor is Flavor.ARDUPILOT:
        assert guided[2] == 4.0 and guided_at < arm < order.index(M.MAV_CMD_NAV_TAKEOFF)   # GUIDED, arm, takeoff
        assert {(m.type_mask, m.coordinate_frame) for _, m in setpoints} == {(0x09C7, M.MAV_FRAME_LOCAL_NED)}
        assert modes[-1][1][2] == 5.0                                                    # LOITER
    else:
        guided_at, guided = next((k, c) for k, c in modes if c[2] == 6.0)              # OFFBOARD, main mode 6
        first_frame = frames.index(next(m for m in frames if m.get_type() == "COMMAND_LONG"
                                         and m.command == M.MAV_CMD_DO_SET_MODE and m.param2 == 6.0))
        before = [m for m in frames[:first_frame] if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
        span_ms = before[-1].time_boot_ms - before[0].time_boot_ms
        assert span_ms > 1000 and len(before) / (span_ms / 1000) > 2                     # > 1 s at > 2 Hz
        assert arm < guided_at
        flown = {(m.type_mask, m.coordinate_frame) for m in frames[first_frame:]
                 if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"}
        assert (0x043F, M.MAV_FRAME_BODY_NED) in flown
        assert modes[-1][1][2:] == (4.0, 3.0)                                           # AUTO.LOITER
    assert all(m.target_system == 1 for m in frames if hasattr(m, "target_system"))      # only the named vehicle


def test_px4_offboard_after_the_stream_broke(serve, monkeypatch):
    """Arming slow enough to break the setpoint stream (more than 0.5 s of vehicle time without one) makes PX4 refuse
    OFFBOARD; the retry streams for more than 1 s again, so the second request is accepted and the bridge flies.
    (With only a top-up before the retry, every retry was refused: the flaky "OFFBOARD refused" under load.)"""
    import time

    from bridge.swarm_link import SwarmLink

    cfg = ScenarioConfig(n_nfz=0, time_limit_s=1e5)
    sitl = serve(circling, scenario=cfg, n_pursuers=1, speedup=1, flavor=Flavor.PX4)     # vehicle time = wall time
    real = SwarmLink.command_all
    offboard: list[list] = []

    def slow_arming(self, calls, timeout_s=1.5):
        results = real(self, calls, timeout_s)
        if any(command == M.MAV_CMD_COMPONENT_ARM_DISARM for _, command, _ in calls):
            time.sleep(0.8)             # 0.8 s without a setpoint: the stream broke
        if any(command == M.MAV_CMD_DO_SET_MODE and params[1] == 6 for _, command, params in calls):
            offboard.append(results)
        return results

    monkeypatch.setattr(SwarmLink, "command_all", slow_arming)
    bridge = Bridge(cfg, circling, BridgeOptions([e["tcp"] for e in sitl.endpoints], mode=SetpointMode.ACCELERATION,
                                                 arm=True, duration_s=1.0), say=lambda s: None)
    report = bridge.fly().control
    assert offboard[0] != [M.MAV_RESULT_ACCEPTED]          # the broken stream was refused ...
    assert offboard[1] == [M.MAV_RESULT_ACCEPTED]          # ... and one retry was enough
    assert report.ticks > 0 and not report.lost

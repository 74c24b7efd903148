"""Faults against the SITL over real sockets: each gives a clear message and leaves the rest of the swarm held."""

from __future__ import annotations

import socket
import threading
import time

import pytest

from bridge.errors import FenceError, PolicyError, UnknownAutopilot, VehicleNotAnswering
from bridge.session import Bridge, BridgeOptions
from sim.config import ScenarioConfig
from sim.sitl.modes import FlightMode
from sim.sitl.wire import mavlink as M, new_codec
from swarm.cli import main
from tests.bridge.policies import circling, wrong_shape
from tests.bridge.proxy import Proxy


def fly(cfg, urls, policy=circling, lines=None, **options):
    say = (lines.append if lines is not None else lambda s: None)
    bridge = Bridge(cfg, policy, BridgeOptions(urls, arm=True, connect_timeout_s=1.5, **options), say=say)
    return bridge.fly()


def silent_listener():
    """A TCP port that accepts and never says anything (a vehicle that never answers)."""
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(1)
    return sock, f"tcp:127.0.0.1:{sock.getsockname()[1]}"


def fake_autopilot(autopilot: int):
    """A TCP peer announcing itself with HEARTBEATs of another autopilot (real pymavlink framing)."""
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(1)
    stop = threading.Event()

    def serve():
        conn, _ = sock.accept()
        codec = new_codec(9)
        while not stop.is_set():
            conn.sendall(M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, autopilot, 0, 0, 3, 3).pack(codec))
            time.sleep(0.1)
        conn.close()

    threading.Thread(target=serve, daemon=True).start()
    return stop, f"tcp:127.0.0.1:{sock.getsockname()[1]}"


def held(sitl, i):
    return sitl.vehicles[i].mode is FlightMode.LOITER


def test_vehicle_that_never_answers(serve, cfg):
    sitl = serve(n_pursuers=1, lockstep=True, speedup=50)
    sock, url = silent_listener()
    with pytest.raises(VehicleNotAnswering, match=url):
        fly(cfg, [sitl.endpoints[0]["tcp"], url])
    sock.close()
    assert held(sitl, 0) and not sitl.vehicles[0].armed


def test_unknown_autopilot(serve, cfg):
    sitl = serve(n_pursuers=1, lockstep=True, speedup=50)
    stop, url = fake_autopilot(M.MAV_AUTOPILOT_GENERIC)
    with pytest.raises(UnknownAutopilot, match="GENERIC is neither ArduPilot nor PX4"):
        fly(cfg, [sitl.endpoints[0]["tcp"], url])
    stop.set()
    assert held(sitl, 0)


def test_fence_that_fails_to_download(serve, cfg):
    sitl = serve(n_pursuers=2, lockstep=True, speedup=50)
    proxy = Proxy(sitl.endpoints[0]["tcp"], drop_ids={M.MAVLINK_MSG_ID_MISSION_ITEM_INT})
    with pytest.raises(FenceError, match="fence item 0 of .* never came"):
        fly(cfg, [proxy.url, sitl.endpoints[1]["tcp"]])
    proxy.close()
    assert held(sitl, 1) and not sitl.vehicles[1].armed


def test_vehicle_that_vanishes_mid_flight(serve):
    cfg = ScenarioConfig(n_nfz=0, time_limit_s=1e5)          # nothing ends the episode: everyone circles
    sitl = serve(circling, scenario=cfg, n_pursuers=3, lockstep=True, speedup=50, lockstep_timeout_s=0.2)
    proxy = Proxy(sitl.endpoints[1]["tcp"])
    urls = [sitl.endpoints[0]["tcp"], proxy.url, sitl.endpoints[2]["tcp"]]
    lines: list[str] = []
    threading.Timer(2.0, lambda: setattr(proxy, "silent", True)).start()
    report = fly(cfg, urls, lines=lines, sync=True, duration_s=6.0, record=True).control
    proxy.close()
    assert list(report.lost) == ["vehicle 2"] and "no HEARTBEAT" in report.lost["vehicle 2"]
    assert any("vehicle 2 lost: no HEARTBEAT" in line and "2 vehicle(s) re-plan" in line for line in lines)
    assert report.records[-1].alive.tolist() == [True, False, True]
    assert report.ticks > 10
    assert held(sitl, 0) and held(sitl, 2)          # end of the run: the rest hold


def test_vehicle_whose_link_comes_back_rejoins(serve, tmp_path):
    from logs import schemas as S
    from logs.reader import open_run
    from logs.runlog import RunLog

    cfg = ScenarioConfig(n_nfz=0, time_limit_s=1e5)          # nothing ends the episode: everyone circles
    sitl = serve(circling, scenario=cfg, n_pursuers=3, lockstep=True, speedup=50, lockstep_timeout_s=0.2)
    proxy = Proxy(sitl.endpoints[1]["tcp"])
    urls = [sitl.endpoints[0]["tcp"], proxy.url, sitl.endpoints[2]["tcp"]]
    lines: list[str] = []
    threading.Timer(2.0, lambda: setattr(proxy, "silent", True)).start()
    at_return = {}

    def come_back():
        at_return["setpoints"] = sitl.vehicles[1].counters["setpoint"]
        proxy.silent = False

    threading.Timer(5.0, come_back).start()
    with RunLog.open(tmp_path / "run.mcap", {"command": "test"}, cfg=cfg, process=False) as log:
        bridge = Bridge(cfg, circling, BridgeOptions(urls, arm=True, connect_timeout_s=1.5, sync=True, duration_s=9.0,
                                                     record=True), log=log, say=lines.append)
        report = bridge.fly().control
    proxy.close()
    assert list(report.lost) == ["vehicle 2"] and "no HEARTBEAT" in report.lost["vehicle 2"]
    assert report.rejoined == ["vehicle 2"]
    assert any("vehicle 2 rejoined" in line and "3 vehicle(s) re-plan" in line for line in lines)
    alive = [r.alive.tolist() for r in report.records]
    assert [False] in [a[1:2] for a in alive] and alive[-1] == [True, True, True]   # out, then back in
    run = open_run(tmp_path / "run.mcap")
    events = [(m.decoded["sysid"], m.decoded["kind"]) for m in run.messages({S.T_LINK_EVENTS})]
    assert events.index((2, "lost")) < events.index((2, "recovered"))
    assert sitl.vehicles[1].counters["setpoint"] > at_return["setpoints"] + 10   # flown by the bridge again


def test_bad_policy_output_holds_everyone(serve, cfg):
    sitl = serve(n_pursuers=2, lockstep=True, speedup=50)
    with pytest.raises(PolicyError, match="shape"):
        fly(cfg, [e["tcp"] for e in sitl.endpoints], policy=wrong_shape, sync=True)
    assert held(sitl, 0) and held(sitl, 1)


def test_incompatible_observation_spec_is_refused(tmp_path, cfg, capsys):
    from policies.checkpoint import actor_payload, save
    from policies.networks import Actor
    from sim.observe import OBS_DIM

    path = save(tmp_path / "other.pt", actor_payload(Actor(OBS_DIM, 2), "pursuer", cfg.replace(radar_range_m=50.0)))
    assert main(["fly", "--policy", str(path), "--sitl", "2", "--arm", "--no-log"]) == 2
    err = capsys.readouterr().err
    assert "incompatible observation spec" in err and "radar_range_m" in err

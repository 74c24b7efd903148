"""Each vehicle flies on its own, over real sockets: one armed in GUIDED takes off and follows its setpoints while
the others sit on the ground; only the enemy and the episode clock wait for every pursuer; in lockstep a vehicle
on the ground does not hold the step."""

import time

import numpy as np

from sim.sitl.wire import mavlink as M
from tests.sitl.client import Client


def _wait(cond, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


def test_armed_in_guided_sits_until_takeoff_then_flies_alone(serve):
    sitl = serve(n_pursuers=3, speedup=10)
    start = sitl.world()
    c = Client(sitl.endpoints[0]["tcp"])
    assert c.set_mode_guided() == M.MAV_RESULT_ACCEPTED and c.arm() == M.MAV_RESULT_ACCEPTED
    time.sleep(0.3)                                          # 3 s simulated: armed, but nobody asked it to fly
    assert not sitl.vehicles[0].in_air and sitl.world().pos_m[0, 0].tolist() == start.pos_m[0, 0].tolist()
    assert c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 30) == M.MAV_RESULT_ACCEPTED
    c.interval(M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 10)
    assert c.recv("EXTENDED_SYS_STATE", lambda m: m.landed_state == M.MAV_LANDED_STATE_IN_AIR)
    assert _wait(lambda: sitl.world().pos_m[0, 0].tolist() != start.pos_m[0, 0].tolist())
    world = sitl.world()
    assert world.pos_m[0, 1:].tolist() == start.pos_m[0, 1:].tolist()   # the others and the enemy wait
    assert int(world.step[0]) == 0 and not sitl.episode.started
    assert not sitl.vehicles[1].in_air and not sitl.vehicles[2].in_air


def test_lockstep_waits_for_the_flying_vehicle_only_and_the_episode_for_all(serve):
    sitl = serve(n_pursuers=3, lockstep=True, lockstep_timeout_s=30.0, speedup=50)
    clients = [Client(e["tcp"]) for e in sitl.endpoints]
    first = clients[0]
    first.set_mode_guided(), first.arm()
    assert first.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 30) == M.MAV_RESULT_ACCEPTED
    start = sitl.world()
    for _ in range(4):                                       # one step per setpoint, none held by the others
        tick = sitl.clock.tick_us
        first.velocity_yaw(1, 0.0, 2.5, 0.0)                 # NED: east at full speed
        assert _wait(lambda: sitl.clock.tick_us == tick + sitl.clock.dt_us)
    tick = sitl.clock.tick_us
    time.sleep(0.5)                                          # 25 idle steps' worth: the flying vehicle holds it
    assert sitl.clock.tick_us == tick and sitl.stats()["lockstep_timeouts"] == 0
    moved = sitl.world()
    assert np.hypot(*(moved.pos_m[0, 0] - start.pos_m[0, 0])) >= 4 * sitl.cfg.dt_s * sitl.cfg.pursuer_speed_min_m_s
    assert moved.pos_m[0, 1:].tolist() == start.pos_m[0, 1:].tolist() and int(moved.step[0]) == 0
    for sysid, c in enumerate(clients[1:], start=2):
        c.set_mode_guided(sysid), c.arm(sysid)
    first.velocity_yaw(1, 0.0, 2.5, 0.0)
    first.recv("STATUSTEXT", lambda m: "started" in m.text)
    assert all(v.in_air for v in sitl.vehicles)
    for sysid, c in enumerate(clients, start=1):
        c.velocity_yaw(sysid, 0.0, 2.5, 0.0)
    assert _wait(lambda: int(sitl.world().step[0]) >= 1)
    assert sitl.world().pos_m[0, -1].tolist() != start.pos_m[0, -1].tolist()   # the enemy is inbound
    for c in clients:
        c.close()

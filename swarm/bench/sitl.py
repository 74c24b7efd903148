"""`swarm bench sitl`: the SITL's two performance targets, each with its client in a separate process.

1. Real time: 100 vehicles, a client asking each for 5 telemetry messages at 10 Hz (5000 messages/s in all).
   Reported: messages received per second and per vehicle-message (target 10 Hz), deadlines missed by the
   server (a stream more than one interval late), and the server's CPU use (fraction of one core).
2. Lockstep: 6 vehicles in GUIDED, a client that answers every step's telemetry with a setpoint at once.
   Reported: world steps per second (target >= 200) and lockstep timeouts (target 0).
The enemy is a tiny built-in policy (it circles), so the figures measure the SITL and not a policy; `swarm
bench sim` covers the step. No episode ends during a measurement (no NFZs, long time limit).
"""

from __future__ import annotations

import json
import multiprocessing as mp
import platform
import socket
import time

import numpy as np

from sim.config import ScenarioConfig
from sim.sitl.server import Sitl, SitlOptions
from swarm.bench.fixtures import bench_scenario, circling_evader, grid_world

REALTIME_VEHICLES, REALTIME_RATE_HZ, REALTIME_SECONDS = 100, 10.0, 8.0
LOCKSTEP_VEHICLES, LOCKSTEP_SECONDS = 6, 5.0


# -- clients (run in a child process) ----------------------------------------------------------------
def _connect(endpoints: list[str]):
    from sim.sitl.wire import new_codec
    socks = []
    for ep in endpoints:
        _, host, port = ep.split(":")
        s = socket.create_connection((host, int(port)), timeout=5)
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        socks.append(s)
    return socks, [new_codec(255, 190) for _ in endpoints]


def _realtime_client(endpoints: list[str], seconds: float, out: mp.Queue) -> None:
    import selectors
    from sim.sitl.wire import mavlink as M
    socks, codecs = _connect(endpoints)
    msgs = (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, M.MAVLINK_MSG_ID_ATTITUDE,
            M.MAVLINK_MSG_ID_VFR_HUD, M.MAVLINK_MSG_ID_SYS_STATUS)
    names = {"GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "ATTITUDE", "VFR_HUD", "SYS_STATUS"}
    for i, (s, c) in enumerate(zip(socks, codecs)):
        for msg_id in msgs:
            s.sendall(M.MAVLink_command_long_message(i + 1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id,
                                                     1e6 / REALTIME_RATE_HZ, 0, 0, 0, 0, 0).pack(c))
    sel = selectors.DefaultSelector()
    for i, s in enumerate(socks):
        s.setblocking(False)
        sel.register(s, selectors.EVENT_READ, i)
    counts = np.zeros(len(socks), dtype=np.int64)
    t_start = time.monotonic() + 1.0                      # 1 s warm-up
    t_end = t_start + seconds
    started = False
    while time.monotonic() < t_end:
        if not started and time.monotonic() >= t_start:
            out.put("window")                               # the server samples its CPU time now
            started = True
        for key, _ in sel.select(0.1):
            try:
                data = key.fileobj.recv(65536)
            except BlockingIOError:
                continue
            parsed = codecs[key.data].parse_buffer(data) or ()
            if time.monotonic() >= t_start:
                counts[key.data] += sum(1 for m in parsed if m.get_type() in names)
    out.put("window")
    out.put({"counts": counts.tolist(), "seconds": seconds})
    for s in socks:
        s.close()


def _lockstep_client(endpoints: list[str], seconds: float, out: mp.Queue) -> None:
    import math
    import selectors
    from sim.sitl.wire import mavlink as M
    socks, codecs = _connect(endpoints)
    for i, (s, c) in enumerate(zip(socks, codecs)):
        sysid = i + 1
        for msg_id in (M.MAVLINK_MSG_ID_ATTITUDE, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED):
            s.sendall(M.MAVLink_command_long_message(sysid, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, 1e5,
                                                     0, 0, 0, 0, 0).pack(c))
        s.sendall(M.MAVLink_command_long_message(sysid, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0,
                                                 0).pack(c))
        s.sendall(M.MAVLink_command_long_message(sysid, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0).pack(c))
    sel = selectors.DefaultSelector()
    for i, s in enumerate(socks):
        sel.register(s, selectors.EVENT_READ, i)
    yaw = [0.0] * len(socks)
    answered = 0
    first = last = None                                    # wall times of vehicle 1's first/last answer
    steps_seen = 0
    t_end = time.monotonic() + seconds + 1.0
    while time.monotonic() < t_end:
        for key, _ in sel.select(0.1):
            i, s = key.data, key.fileobj
            for m in codecs[i].parse_buffer(s.recv(65536)) or ():
                kind = m.get_type()
                if kind == "ATTITUDE":
                    yaw[i] = m.yaw
                elif kind == "LOCAL_POSITION_NED" and m.z < 0:      # flying: answer this step at once
                    v = max(math.hypot(m.vx, m.vy), 1.0)
                    target = yaw[i] + 0.2
                    s.sendall(M.MAVLink_set_position_target_local_ned_message(
                        0, i + 1, 1, M.MAV_FRAME_LOCAL_NED, 0x09C7, 0, 0, 0, v * math.cos(target),
                        v * math.sin(target), 0, 0, 0, 0, target, 0).pack(codecs[i]))
                    answered += 1
                    if i == 0:
                        now = time.monotonic()
                        first = now if first is None else first
                        last, steps_seen = now, steps_seen + 1
    rate = (steps_seen - 1) / (last - first) if first is not None and last > first else 0.0
    out.put({"answered": answered, "steps_per_s": rate, "steps": steps_seen})
    for s in socks:
        s.close()


# -- the two measurements ------------------------------------------------------------------------------
def _run(cfg: ScenarioConfig, n: int, options: SitlOptions, client, seconds: float, cpu_marks: list | None = None):
    sitl = Sitl(cfg, options, circling_evader, world_factory=lambda k: grid_world(cfg, n))
    endpoints = [ep["tcp"] for ep in sitl.open()]
    thread = sitl.start_thread()
    ctx = mp.get_context("spawn")
    out = ctx.Queue()
    proc = ctx.Process(target=client, args=(endpoints, seconds, out), daemon=True)
    proc.start()
    try:
        result = out.get(timeout=seconds + 60)
        while result == "window":                          # the client's measurement window opens/closes
            if cpu_marks is not None:
                cpu_marks.append((time.process_time(), time.monotonic()))
            result = out.get(timeout=seconds + 60)
        return sitl, result
    finally:
        proc.join(10)
        sitl.stop()
        thread.join(10)


def bench_realtime() -> dict:
    cfg = bench_scenario()
    marks: list = []
    sitl, result = _run(cfg, REALTIME_VEHICLES, SitlOptions(n_pursuers=REALTIME_VEHICLES, tcp_base_port=0),
                        _realtime_client, REALTIME_SECONDS, marks)
    (cpu0, wall0), (cpu1, wall1) = marks[0], marks[-1]
    cpu, wall = cpu1 - cpu0, wall1 - wall0
    counts = np.asarray(result["counts"])
    per_msg_hz = counts / result["seconds"] / 5
    stats = sitl.stats()
    return {
        "vehicles": REALTIME_VEHICLES, "messages_per_vehicle": 5, "rate_hz_requested": REALTIME_RATE_HZ,
        "received_msgs_per_s": round(float(counts.sum() / result["seconds"]), 1),
        "per_message_hz_min": round(float(per_msg_hz.min()), 2),
        "per_message_hz_mean": round(float(per_msg_hz.mean()), 2),
        "missed_deadlines": int(stats.get("stream_missed", 0)), "late_world_steps": int(stats.get("late_ticks", 0)),
        "server_cpu_fraction_of_one_core": round(cpu / wall, 3),
    }


def bench_lockstep() -> dict:
    cfg = bench_scenario()
    opts = SitlOptions(n_pursuers=LOCKSTEP_VEHICLES, tcp_base_port=0, lockstep=True, lockstep_timeout_s=1.0,
                       speedup=50.0)
    sitl, result = _run(cfg, LOCKSTEP_VEHICLES, opts, _lockstep_client, LOCKSTEP_SECONDS)
    stats = sitl.stats()
    return {"vehicles": LOCKSTEP_VEHICLES, "world_steps": int(result["steps"]),
            "steps_per_s": round(float(result["steps_per_s"]), 1),   # from the client's first to last answer
            "lockstep_timeouts": int(stats.get("lockstep_timeouts", 0)),
            "setpoints_answered": int(result["answered"])}


def run_bench_sitl(json_out: bool = False) -> dict:
    figures = {"machine": f"{platform.machine()} {mp.cpu_count()} CPUs, Python {platform.python_version()}",
               "realtime": bench_realtime(), "lockstep": bench_lockstep()}
    rt, ls = figures["realtime"], figures["lockstep"]
    figures["targets_met"] = {
        "realtime_100x5_at_10hz": rt["per_message_hz_min"] >= 0.95 * REALTIME_RATE_HZ and rt["missed_deadlines"] == 0
        and rt["server_cpu_fraction_of_one_core"] < 1.0,
        "lockstep_200_steps_per_s": ls["steps_per_s"] >= 200 and ls["lockstep_timeouts"] == 0,
    }
    if json_out:
        print(json.dumps(figures, indent=2))
    else:
        print(f"swarm bench sitl ({figures['machine']})")
        print(f"  real time: {rt['vehicles']} vehicles x {rt['messages_per_vehicle']} messages at "
              f"{rt['rate_hz_requested']:g} Hz -> {rt['received_msgs_per_s']} msg/s received, per message "
              f"min {rt['per_message_hz_min']} Hz mean {rt['per_message_hz_mean']} Hz, {rt['missed_deadlines']} "
              f"missed deadlines, server CPU {rt['server_cpu_fraction_of_one_core']:.0%} of one core")
        print(f"  lockstep: {ls['vehicles']} vehicles, client answering at once -> {ls['steps_per_s']} steps/s, "
              f"{ls['lockstep_timeouts']} timeouts")
        print(f"  targets met: {figures['targets_met']}")
    return figures

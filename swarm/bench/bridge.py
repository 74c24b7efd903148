"""`swarm bench bridge`: the bridge's latency and rate, against a SITL in a separate process (on the other core).

1. Latency: a lockstep SITL with 6 and with 50 vehicles; the bridge ticks on each telemetry instant. Reported:
   p50 / p99 of the time from the last telemetry message of a tick read to the last setpoint sent (target: p99 <
   5 ms at 6 vehicles), and the same figures divided by a reference measured in this run: decoding that tick's
   telemetry and encoding its setpoints with pymavlink alone (no sockets, no world, no policy).
2. Rate: a real-time SITL with 50 vehicles, the bridge at 10 Hz for a few seconds on one core. Reported: ticks,
   missed ticks (target 0), mean tick cost as a fraction of the period.
The SITL is `python -m swarm.bench.grid_sitl` (a grid of circling pursuers); the policy circles every UAV
(`swarm.bench.fixtures.circling`: it costs nothing), so the figures measure the bridge. 50 vehicles are more than
one world's pursuer slots (n_pursuers_max), so they fly as teams of that many (B worlds, one policy call).
"""

from __future__ import annotations

import json
import os
import time

import numpy as np

from bridge.session import Bridge, BridgeOptions
from bridge.wire import mavlink as M, new_codec
from sim.config import ScenarioConfig
from sim.world import World
from swarm.bench import grid_sitl
from swarm.bench.fixtures import bench_scenario, circling

LATENCY_SIZES = (6, 50)
LATENCY_TICKS = 300
RATE_VEHICLES, RATE_HZ, RATE_SECONDS = 50, 10.0, 6.0


def _cores() -> tuple[int | None, int | None]:
    """(bridge core, SITL core): two different cores where there are two."""
    if not hasattr(os, "sched_getaffinity"):
        return None, None
    cores = sorted(os.sched_getaffinity(0))
    return cores[0], cores[-1] if len(cores) > 1 else None


def _fly(cfg: ScenarioConfig, urls: list[str], sync: bool, rate_hz: float | None = None,
         duration_s: float | None = None, ticks: int | None = None):
    """Fly the SITL with the circling policy until `ticks` policy calls or `duration_s`; the control report."""
    calls = {"n": 0}

    def policy(world: World, c: ScenarioConfig) -> np.ndarray:
        calls["n"] += 1
        return circling(world, c)

    bridge = Bridge(cfg, policy, BridgeOptions(urls, arm=True, sync=sync, rate_hz=rate_hz, duration_s=duration_s,
                                               connect_timeout_s=20.0), say=lambda s: None)
    return bridge.fly(should_stop=lambda: ticks is not None and calls["n"] >= ticks).control


def codec_reference_s(n: int, repeats: int = 200) -> float:
    """Seconds to decode one tick's telemetry (LOCAL_POSITION_NED, ATTITUDE, EXTENDED_SYS_STATE, ADSB_VEHICLE,
    OBSTACLE_DISTANCE_3D per vehicle) and encode one setpoint per vehicle, with pymavlink alone."""
    tx = new_codec()
    frames = b"".join(m.pack(tx) for m in (
        M.MAVLink_local_position_ned_message(1000, 100.0, 200.0, -30.0, 1.0, 2.0, 0.0),
        M.MAVLink_attitude_message(1000, 0.0, 0.0, 0.5, 0.0, 0.0, 0.1),
        M.MAVLink_extended_sys_state_message(0, M.MAV_LANDED_STATE_IN_AIR),
        M.MAVLink_adsb_vehicle_message(1, -353632610, 1491652300, 0, 614000, 9000, 300, 0, b"ENEMY", 14, 0, 0, 0),
        M.MAVLink_obstacle_distance_3d_message(1000, 3, 1, 1, 10.0, 20.0, -30.0, 0.0, 1e4)))
    rx, out = new_codec(), new_codec()
    start = time.perf_counter()
    for _ in range(repeats):
        for _ in range(n):
            rx.parse_buffer(frames)
            M.MAVLink_set_position_target_local_ned_message(
                1000, 1, 1, 1, 0x09C7, 0, 0, 0, 1.0, 2.0, 0, 0, 0, 0, 0.5, 0).pack(out)
    return (time.perf_counter() - start) / repeats


def run_bench_bridge(json_out: bool = False, latency_ticks: int = LATENCY_TICKS, rate_seconds: float = RATE_SECONDS,
                     sizes: tuple[int, ...] = LATENCY_SIZES) -> dict:
    cfg = bench_scenario()
    bridge_core, sitl_core = _cores()
    if bridge_core is not None and sitl_core is not None and bridge_core != sitl_core:
        os.sched_setaffinity(0, {bridge_core})
    result = {"machine": f"{os.cpu_count()} CPUs", "latency": [], "rate": {}}
    try:
        for n in sizes:
            proc, urls = grid_sitl.start(n, True, sitl_core)
            try:
                report = _fly(cfg, urls, sync=True, ticks=latency_ticks)
            finally:
                proc.kill()
                proc.wait()
            lat = np.array(report.latency_s[5:]) * 1e3
            ref = codec_reference_s(n) * 1e3
            row = {"vehicles": n, "ticks": len(lat), "p50_ms": float(np.percentile(lat, 50)),
                   "p99_ms": float(np.percentile(lat, 99)), "reference_codec_ms": ref}
            row["p50_ratio"], row["p99_ratio"] = row["p50_ms"] / ref, row["p99_ms"] / ref
            result["latency"].append(row)
        proc, urls = grid_sitl.start(RATE_VEHICLES, False, sitl_core)
        try:
            report = _fly(cfg, urls, sync=False, rate_hz=RATE_HZ, duration_s=rate_seconds)
        finally:
            proc.kill()
            proc.wait()
        cost = np.array(report.compute_s)
        result["rate"] = {"vehicles": RATE_VEHICLES, "rate_hz": RATE_HZ, "seconds": rate_seconds,
                          "ticks": report.ticks, "missed_ticks": report.missed_ticks,
                          "mean_tick_cost_fraction_of_period": float(cost.mean() * RATE_HZ) if len(cost) else None,
                          "max_tick_cost_ms": float(cost.max() * 1e3) if len(cost) else None,
                          "lost": report.lost}
    finally:
        if hasattr(os, "sched_setaffinity"):
            os.sched_setaffinity(0, set(range(os.cpu_count() or 1)))
    if json_out:
        print(json.dumps(result, indent=2))
    else:
        _print(result)
    return result


def _print(result: dict) -> None:
    print(f"swarm bench bridge ({result['machine']}; SITL in another process, bridge pinned to one core)")
    print("latency, last telemetry message of a tick -> last setpoint sent (lockstep SITL, one tick per instant);")
    print("reference: pymavlink alone decoding that tick's telemetry and encoding its setpoints")
    print(f"{'vehicles':>8} {'ticks':>6} {'p50 ms':>8} {'p99 ms':>8} {'ref ms':>8} {'p50/ref':>8} {'p99/ref':>8}")
    for r in result["latency"]:
        print(f"{r['vehicles']:>8} {r['ticks']:>6} {r['p50_ms']:>8.2f} {r['p99_ms']:>8.2f} "
              f"{r['reference_codec_ms']:>8.2f} {r['p50_ratio']:>8.1f} {r['p99_ratio']:>8.1f}")
    r = result["rate"]
    print(f"rate: {r['vehicles']} vehicles at {r['rate_hz']:g} Hz for {r['seconds']:g} s (real-time SITL): "
          f"{r['ticks']} ticks, {r['missed_ticks']} missed; mean tick cost {100 * r['mean_tick_cost_fraction_of_period']:.1f}% "
          f"of the period, max {r['max_tick_cost_ms']:.1f} ms")

"""`swarm faults soak`: a real-time SITL with N vehicles in a child process (`python -m swarm.bench.grid_sitl`: a grid
of circling pursuers, no episode end) and the bridge at R Hz for S seconds; memory (RSS of both processes) and the
bridge's telemetry-to-setpoint latency sampled over time.
"""

from __future__ import annotations

import os
import time

import numpy as np


def rss_mib(pid: int | str = "self") -> float:
    """Resident memory of a process in MiB (Linux /proc)."""
    try:
        with open(f"/proc/{pid}/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return float("nan")


def soak(vehicles: int = 50, seconds: float = 600.0, rate_hz: float = 10.0, sample_s: float = 10.0,
         say=print) -> dict:
    """The soak run; a dict of samples and figures."""
    from bridge.session import Bridge, BridgeOptions
    from swarm.bench import grid_sitl
    from swarm.bench.fixtures import bench_scenario, circling

    cfg = bench_scenario()
    proc, urls = grid_sitl.start(vehicles)
    samples: list[dict] = []
    try:
        t0 = time.monotonic()
        last = [-sample_s]

        def sample() -> bool:
            now = time.monotonic() - t0
            if now - last[0] >= sample_s:
                last[0] = now
                row = {"t_s": round(now, 1), "bridge_rss_mib": round(rss_mib(), 1),
                       "sitl_rss_mib": round(rss_mib(proc.pid), 1), "sitl_alive": proc.poll() is None}
                samples.append(row)
                say(f"  t {row['t_s']:7.1f} s  bridge RSS {row['bridge_rss_mib']:7.1f} MiB  SITL RSS "
                    f"{row['sitl_rss_mib']:7.1f} MiB")
            return False

        bridge = Bridge(cfg, circling, BridgeOptions(urls, arm=True, rate_hz=rate_hz, duration_s=seconds,
                                                     connect_timeout_s=30.0), say=lambda s: None)
        report = bridge.fly(should_stop=sample).control
    finally:
        proc.kill()
        proc.wait()
    lat = np.array(report.latency_s) * 1e3
    per_min = max(1, int(60 * rate_hz))
    windows = [lat[i:i + per_min] for i in range(0, len(lat), per_min)]
    return {
        "vehicles": vehicles, "seconds": seconds, "rate_hz": rate_hz, "ticks": report.ticks,
        "missed_ticks": report.missed_ticks, "lost": report.lost, "ended": report.ended,
        "latency_ms": {"p50": float(np.percentile(lat, 50)) if len(lat) else None,
                       "p99": float(np.percentile(lat, 99)) if len(lat) else None,
                       "max": float(lat.max()) if len(lat) else None},
        "latency_by_minute_ms": [{"minute": i, "p50": round(float(np.percentile(w, 50)), 2),
                                  "p99": round(float(np.percentile(w, 99)), 2)} for i, w in enumerate(windows)
                                 if len(w)],
        "memory": samples,
    }

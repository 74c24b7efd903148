"""`swarm bench log`: messages per second logged, serialisation included, against references in the same run.

Cases (each writes a real zstd-chunked MCAP file to a temporary directory and closes it):
- `reference_mcap_bytes`: the mcap library's Writer adding ready 40-byte payloads in the caller's thread (the
  library's ceiling; every ratio is against it);
- `reference_mcap_json`: json.dumps + the same Writer, in the caller's thread;
- `runlog_mavlink`: RunLog.log_mavlink of 40-byte frames (enqueue -> writer thread -> file);
- `runlog_telemetry`: RunLog.log_telemetry of decoded telemetry dicts (JSON on the writer thread);
- `runlog_world`: RunLog.log_world of a 7-agent, 6-NFZ world with obs, actions and rewards (7 messages a step:
  state, SceneUpdate, PosesInFrame, FrameTransforms, observations, actions, rewards).
Rates count from the first call to the end of close() (the file is complete). `caller_us_per_call` is what the
calling (control) thread pays per call.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

import numpy as np
from mcap.writer import CompressionType, Writer

TARGET_MSGS_PER_S = 60_000
_FRAME = bytes.fromhex("fd1c000042010121000000") + bytes(28) + b"\x12\x34"   # 41-byte MAVLink 2 frame shape
_TELEMETRY = {"time_boot_ms": 123456, "lat": 473977418, "lon": 85455938, "alt": 488000, "relative_alt": 30000,
              "vx": 120, "vy": -35, "vz": 0, "hdg": 9000}


def _world(cfg):
    from sim.world import World

    rng = np.random.default_rng(0)
    B, A, K = 1, cfg.n_pursuer_slots + 1, cfg.n_nfz
    return World(pos_m=rng.uniform(0, 500, (B, A, 2)), speed_m_s=np.full((B, A), 2.0),
                 heading_rad=rng.uniform(-3, 3, (B, A)), alive=np.ones((B, A), bool), present=np.ones((B, A), bool),
                 slot=np.tile(np.arange(A), (B, 1)) - np.eye(A, dtype=int)[-1], n_slots=np.full(B, A - 1),
                 pa_center_m=np.full((B, 2), 250.0), pa_radius_m=np.full(B, 30.0),
                 nfz_center_m=rng.uniform(0, 500, (B, K, 2)), nfz_radius_m=np.full((B, K), 20.0),
                 nfz_present=np.ones((B, K), bool), step=np.zeros(B, np.int64), outcome=np.zeros(B, np.int8))


def _reference(path: Path, n: int, as_json: bool) -> float:
    encode = json.JSONEncoder(separators=(",", ":"), check_circular=False).encode
    t0 = time.perf_counter()
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=512 * 1024, compression=CompressionType.ZSTD)
        w.start()
        ch = w.register_channel("/bench", "json" if as_json else "mavlink2", 0)
        for k in range(n):
            data = encode(_TELEMETRY).encode() if as_json else _FRAME
            w.add_message(ch, k, data, k)
        w.finish()
    return time.perf_counter() - t0


def _runlog(path: Path, n: int, kind: str) -> tuple[float, float, int, dict]:
    from logs.metadata import run_metadata
    from logs.runlog import RunLog
    from sim.config import ScenarioConfig
    from sim.observe import OBS_DIM

    cfg = ScenarioConfig()
    log = RunLog.open(path, run_metadata("bench", cfg), cfg=cfg, queue_max=max(2 * n, 1000))
    world = _world(cfg)
    A = world.n_agents
    obs, actions, rewards = np.zeros((1, A, OBS_DIM), np.float32), np.zeros((1, A, 2)), np.zeros((1, A))
    t0 = time.perf_counter()
    if kind == "mavlink":
        for k in range(n):
            log.log_mavlink(_FRAME, "from_vehicle", 1 + k % 4, t_ns=k)
        per_call = n
    elif kind == "telemetry":
        for k in range(n):
            log.log_telemetry(1 + k % 4, "GLOBAL_POSITION_INT", dict(_TELEMETRY), time_s=k * 0.01, t_ns=k)
        per_call = n
    else:
        per_call = n // 7
        for k in range(per_call):
            log.log_world(world, cfg, sim_time_s=k * cfg.dt_s, obs=obs, actions=actions, rewards=rewards,
                          wall_time_ns=k)
    t_calls = time.perf_counter() - t0
    stats = log.close()
    return time.perf_counter() - t0, t_calls, per_call, stats


def run_bench_log(json_out: bool = False, n: int = 60_000) -> dict:
    """Run every case once; returns {case: {messages, seconds, msgs_per_s, ratio_to_reference, ...}}."""
    results: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="swarm-bench-log-") as tmp:
        d = Path(tmp)
        for name, as_json in (("reference_mcap_bytes", False), ("reference_mcap_json", True)):
            s = _reference(d / f"{name}.mcap", n, as_json)
            results[name] = {"messages": n, "seconds": s, "msgs_per_s": n / s}
        ref = results["reference_mcap_bytes"]["msgs_per_s"]
        for kind in ("mavlink", "telemetry", "world"):
            total, calls, n_calls, stats = _runlog(d / f"{kind}.mcap", n, kind)
            written = stats["written"]
            results[f"runlog_{kind}"] = {"messages": written, "seconds": total, "msgs_per_s": written / total,
                                         "caller_us_per_call": 1e6 * calls / max(n_calls, 1),
                                         "dropped": stats["dropped"]}
        for name, r in results.items():
            r["ratio_to_reference"] = r["msgs_per_s"] / ref
    summary = {"target_msgs_per_s": TARGET_MSGS_PER_S, "cases": results,
               "meets_target": results["runlog_mavlink"]["msgs_per_s"] >= TARGET_MSGS_PER_S
               and results["runlog_telemetry"]["msgs_per_s"] >= TARGET_MSGS_PER_S}
    if json_out:
        print(json.dumps(summary, indent=2))
    else:
        print(f"swarm bench log: {n} messages per case, zstd chunks (target {TARGET_MSGS_PER_S:,} msg/s)")
        for name, r in results.items():
            extra = f"  caller {r['caller_us_per_call']:.2f} us/call" if "caller_us_per_call" in r else ""
            print(f"  {name:22s} {r['msgs_per_s']:>10,.0f} msg/s  x{r['ratio_to_reference']:.2f} of reference{extra}")
        print("  meets target" if summary["meets_target"] else "  below target")
    return summary

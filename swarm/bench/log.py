"""`swarm bench log`: the log benchmark (`swarm.bench.log_rates`, messages per second) and what logging costs a
lockstep SITL + bridge run, measured with and without logging in the same run.

The flight case lives here, on the floor that may wire the SITL, the bridge and the log together (`logs/` imports
neither `bridge/` nor `sim.sitl`). It flies the episode `swarm demo` flies, the same way: a lockstep SITL serving
the pursuers in a thread of this process, the bridge flying the scripted pursuers over loopback TCP, the run
logged by a `RunLog` as `swarm demo` logs it (raw MAVLink both ways, setpoints, link events, world, observations,
actions). A lockstep run is compute-bound: the SITL steps as soon as every setpoint is in, so the wall time is
the work of the SITL, the bridge and the policy, and logging shows up in it: the calls and the feeder thread in
this process (under its GIL), the writer process wherever no core is idle for it.

The conditions (no log, the MCAP log, the log plus a Rerun recording) fly the same episode (same seed, same
ticks) in rounds, their order rotating from round to round, after one uncounted warm-up round. Reported per
condition: the median and the best wall time from the bridge's first connection to the file being complete
(`RunLog.close` included: the writer process has finished the file and any Rerun recording); the cost = with /
without - 1 as median over median, best over best, and the median of each round's ratio to that round's no-log
run ("paired": the same minutes, the same load; the headline figure, target at most 10%); and the CPU cost:
this process's CPU plus the writer process's CPU over the no-log run's CPU (what logging adds on any core; on
a machine with an idle core the writer's share does not reach the wall time, on a saturated one it does).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import resource
import statistics
import tempfile
import time
from pathlib import Path

TARGET_COST = 0.10
SEED, N_PURSUERS, TIME_LIMIT_S, ROUNDS = 7, 6, 150.0, 9


def _children_cpu_s() -> float:
    """CPU seconds of this process's finished children (the run log's writer process, once it has exited)."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def fly_once(cfg, seed: int, n_pursuers: int, log_path: Path | None, rrd_path: Path | None = None) -> dict:
    """One lockstep episode flown by the bridge; logged to log_path (MCAP; also rrd_path, a Rerun recording)
    when given. Returns wall seconds (fly, and fly + closing the log), ticks, messages written and dropped."""
    from bridge.session import Bridge, BridgeOptions
    from logs.metadata import run_metadata
    from logs.runlog import RunLog
    from policies.scripted import evader, pursuers
    from sim.evaluate import episode_worlds
    from swarm.commands.fly import start_sitl

    log = sink = None
    if log_path is not None:
        if rrd_path is not None:
            from logs.rerun_sink import RerunSink
            sink = RerunSink.create("bench", rrd_path=rrd_path, cfg=cfg)
        log = RunLog.open(log_path, run_metadata("bench", cfg, seed=seed, policy="pursuers=scripted evader=scripted"),
                          cfg=cfg, rerun_sink=sink)
    team = cfg.with_team_size(n_pursuers)
    sitl = start_sitl(cfg, seed, evader, lockstep=True, world_factory=lambda k: episode_worlds(team, seed, k, 1))
    urls = [e["tcp"] for e in sitl.sitl.endpoints]
    t0, cpu0, child0 = time.perf_counter(), time.process_time(), _children_cpu_s()
    try:
        report = Bridge(cfg, pursuers, BridgeOptions(urls, arm=True, sync=True), log=log,
                        say=lambda s: None).fly(should_stop=lambda: sitl.over)
        fly_s = time.perf_counter() - t0
    finally:
        sitl.stop()
    stats = {"written": 0, "dropped": 0}
    if log is not None:
        stats = log.close()               # the writer process has finished the file (and the recording)
        if sink is not None:
            sink.close()
    total_s, cpu_s = time.perf_counter() - t0, time.process_time() - cpu0
    return {"fly_s": fly_s, "total_s": total_s, "cpu_s": cpu_s, "writer_cpu_s": _children_cpu_s() - child0,
            "ticks": report.control.ticks, "written": stats["written"], "dropped": stats["dropped"],
            "lost": dict(report.control.lost)}


def _cost(with_s: float, without_s: float) -> float:
    return with_s / without_s - 1.0


def run_flight_log_cost(rounds: int = ROUNDS, seed: int = SEED, n_pursuers: int = N_PURSUERS,
                        time_limit_s: float = TIME_LIMIT_S, rrd: bool = True, warmup: int = 1,
                        progress=None) -> dict:
    """Rounds of the same episode without logging, with the MCAP log, and (rrd) with the log plus a Rerun
    recording; the conditions' order rotates from round to round, after `warmup` uncounted rounds. Per condition:
    median and best (minimum) wall time, the cost = with / without - 1 three ways (median over median, best over
    best, and the median of each round's ratio to that round's no-log run), and the CPU cost: this process's CPU
    plus the writer process's CPU over the no-log round's CPU, minus 1 (the work logging adds, whether or not a
    core was idle for it). `cost` (the headline, compared with TARGET_COST) is the paired median for MCAP."""
    from sim.config import ScenarioConfig

    cfg = ScenarioConfig(time_limit_s=time_limit_s)
    conditions = ["off", "mcap"] + (["mcap+rrd"] if rrd else [])
    runs: dict[str, list[dict]] = {c: [] for c in conditions}
    with tempfile.TemporaryDirectory(prefix="swarm-bench-logcost-") as tmp:
        for r in range(-warmup, rounds):
            k = r % len(conditions)
            for c in conditions[k:] + conditions[:k]:
                path = None if c == "off" else Path(tmp) / f"{c}-{r}.mcap"
                rrd_path = Path(tmp) / f"{r}.rrd" if c == "mcap+rrd" else None
                run = fly_once(cfg, seed, n_pursuers, path, rrd_path)
                if r >= 0:
                    runs[c].append(run)
                if progress:
                    progress(f"  {'warm-up' if r < 0 else f'round {r + 1}/{rounds}'} {c:9s} {run['total_s']:.3f} s "
                             f"wall, CPU {run['cpu_s']:.3f} + writer {run['writer_cpu_s']:.3f} s, {run['ticks']} ticks")
    off = runs["off"]
    base, base_best = statistics.median(x["total_s"] for x in off), min(x["total_s"] for x in off)
    base_cpu = statistics.median(x["cpu_s"] for x in off)
    result = {"seed": seed, "n_pursuers": n_pursuers, "time_limit_s": time_limit_s, "rounds": rounds,
              "warmup_rounds": warmup, "machine": f"{os.cpu_count()} CPUs",
              "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
              "target_cost": TARGET_COST, "conditions": {}}
    for c, xs in runs.items():
        med, best = statistics.median(x["total_s"] for x in xs), min(x["total_s"] for x in xs)
        total_cpu = [x["cpu_s"] + x["writer_cpu_s"] for x in xs]
        result["conditions"][c] = {
            "median_wall_s": med, "best_wall_s": best, "median_fly_s": statistics.median(x["fly_s"] for x in xs),
            "median_cpu_s": statistics.median(x["cpu_s"] for x in xs),
            "median_writer_cpu_s": statistics.median(x["writer_cpu_s"] for x in xs),
            "walls_s": [x["total_s"] for x in xs], "cpus_s": [x["cpu_s"] for x in xs],
            "writer_cpus_s": [x["writer_cpu_s"] for x in xs], "ticks": [x["ticks"] for x in xs],
            "messages_per_run": xs[0]["written"], "dropped": sum(x["dropped"] for x in xs),
            "cost": _cost(med, base), "cost_best": _cost(best, base_best),
            # per round against that round's no-log run (the same minutes, the same load): robust to a shared machine
            "cost_paired": statistics.median(_cost(x["total_s"], o["total_s"]) for x, o in zip(xs, off)),
            # the work logging adds, on any core: (process CPU + writer CPU) / no-log process CPU - 1
            "cpu_cost": _cost(statistics.median(total_cpu), base_cpu),
            "cpu_cost_paired": statistics.median(_cost(t, o["cpu_s"]) for t, o in zip(total_cpu, off))}
    mcap = result["conditions"]["mcap"]
    result["cost"] = mcap["cost_paired"]
    result["meets_target"] = result["cost"] <= TARGET_COST
    result["same_episode"] = len({x["ticks"] for xs in runs.values() for x in xs}) == 1
    return result


def run_bench_log(json_out: bool = False, n: int = 60_000, rounds: int = ROUNDS) -> dict:
    """`swarm bench log`: swarm.bench.log_rates' message rates, then the logging cost of a lockstep SITL + bridge run."""
    from swarm.bench.log_rates import run_bench_log as message_rates

    if json_out:
        with contextlib.redirect_stdout(io.StringIO()):
            rates = message_rates(json_out=False, n=n)
            flight = run_flight_log_cost(rounds)
        summary = {**rates, "flight_logging_cost": flight}
        print(json.dumps(summary, indent=2))
        return summary
    rates = message_rates(json_out=False, n=n)
    print(f"logging a lockstep SITL + bridge run (swarm demo's episode: seed {SEED}, {N_PURSUERS} pursuers, "
          f"{TIME_LIMIT_S:g} s limit; {rounds} rounds, conditions alternating)")
    flight = run_flight_log_cost(rounds, progress=print)
    base = flight["conditions"]["off"]
    load = ", ".join(f"{x:.1f}" for x in flight["load_average"] or [])
    print(f"  no log: wall median {base['median_wall_s']:.3f} s, best {base['best_wall_s']:.3f} s; process CPU "
          f"median {base['median_cpu_s']:.3f} s; load average {load}")
    for c, r in flight["conditions"].items():
        if c == "off":
            continue
        print(f"  {c:9s} wall median {r['median_wall_s']:.3f} s ({100 * r['cost']:+.1f}%), best "
              f"{r['best_wall_s']:.3f} s ({100 * r['cost_best']:+.1f}%), paired by round "
              f"{100 * r['cost_paired']:+.1f}%;"
              f" CPU {r['median_cpu_s']:.3f} + writer {r['median_writer_cpu_s']:.3f} s ({100 * r['cpu_cost']:+.1f}%,"
              f" paired {100 * r['cpu_cost_paired']:+.1f}%); {r['ticks'][0]} ticks, {r['messages_per_run']} messages, "
              f"{r['dropped']} dropped")
    print(f"  logging (MCAP) costs {100 * flight['cost']:.1f}% of the run's wall time (paired median): "
          + ("meets" if flight["meets_target"] else "misses") + f" the {100 * TARGET_COST:.0f}% target"
          + ("" if flight["same_episode"] else " (note: the rounds did not fly the same number of ticks)"))
    return {**rates, "flight_logging_cost": flight}

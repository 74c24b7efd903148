"""A SITL serving `swarm.bench.fixtures.grid_world`'s N circling pursuers, started as a child process so that it
runs on another core than the bridge it is measured against (`swarm bench bridge`, `swarm faults soak`).

    python -m swarm.bench.grid_sitl N [--lockstep]

prints its TCP endpoints as one JSON line, then serves in real time until killed. `start(n, lockstep, core)` starts
it and reads that line.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys


def start(n: int, lockstep: bool = False, core: int | None = None) -> tuple[subprocess.Popen, list[str]]:
    """The child process serving n vehicles (pinned to `core` where given) and its endpoint URLs."""
    argv = [sys.executable, "-m", "swarm.bench.grid_sitl", str(n)] + (["--lockstep"] if lockstep else [])
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True)
    if core is not None and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(proc.pid, {core})
    try:
        return proc, json.loads(proc.stdout.readline())
    except BaseException:
        proc.kill()
        proc.wait()
        raise


def main(argv: list[str] | None = None) -> None:
    from sim.sitl.server import Sitl, SitlOptions
    from swarm.bench.fixtures import bench_scenario, circling_evader, grid_world

    parser = argparse.ArgumentParser(prog="python -m swarm.bench.grid_sitl", description=__doc__.split("\n\n")[0])
    parser.add_argument("vehicles", type=int, help="pursuers on the grid")
    parser.add_argument("--lockstep", action="store_true", help="step when every vehicle has its setpoint")
    args = parser.parse_args(argv)
    cfg = bench_scenario()
    world = grid_world(cfg, args.vehicles)
    sitl = Sitl(cfg, SitlOptions(n_pursuers=1, tcp_base_port=0, lockstep=args.lockstep, speedup=1.0),
                circling_evader, world_factory=lambda k: world)
    print(json.dumps([e["tcp"] for e in sitl.open()]), flush=True)
    sitl.serve()


if __name__ == "__main__":
    main()

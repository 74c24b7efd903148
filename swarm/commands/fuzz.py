"""`swarm fuzz sitl`: hostile MAVLink input against a SITL over its real sockets; crashes and state changes."""

from __future__ import annotations

import argparse
import json


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "fuzz", help="fuzz the SITL's MAVLink input (random bytes, bad frames, NaN fields, floods, replays)",
        description="Serves a SITL held still (lockstep, vehicles armed in GUIDED, the world waiting for a "
                    "setpoint) and sends it hostile input over TCP in batches; after each batch every link must "
                    "answer a probe and no vehicle or world state may have changed. Prints frames tried, crashes "
                    "and state changes; exits 1 if either is not 0. Kinds: sim/sitl/fuzz_frames.py.")
    sub = p.add_subparsers(dest="target", metavar="TARGET", required=True)
    s = sub.add_parser("sitl", help="fuzz the SITL", description=p.description)
    s.add_argument("--frames", type=int, default=0, metavar="N", help="stop after N frames (default: no limit)")
    s.add_argument("--seconds", type=float, default=60.0, metavar="S",
                   help="stop after S seconds (default 60; 0: only --frames)")
    s.add_argument("--seed", type=int, default=0, help="seed of the input generator (a finding names it)")
    s.add_argument("--signed", action="store_true",
                   help="sign the SITL's links with a fresh random key; adds unsigned, wrongly signed, MAVLink 1 "
                        "and replayed frames")
    s.add_argument("--n-pursuers", type=int, default=3, metavar="N", help="vehicles served (>= 3, default 3)")
    s.add_argument("--batch", type=int, default=20, metavar="K", help="inputs between state checks (default 20)")
    s.add_argument("--json", action="store_true", help="print the report as JSON")
    s.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import os
    import sys
    import time

    from policies.scripted import evader
    from sim.config import ScenarioConfig
    from sim.sitl.fuzz import FuzzError, run_fuzz
    from swarm.errors import UserError

    if args.frames < 0 or args.seconds < 0 or (args.frames == 0 and args.seconds == 0):
        raise UserError("give --frames N > 0 or --seconds S > 0")
    if args.batch < 1:
        raise UserError("--batch must be at least 1")
    last = [0.0]

    def progress(report) -> None:
        now = time.monotonic()
        if not args.json and now - last[0] >= 5.0:
            last[0] = now
            print(f"  {report.summary()}", file=sys.stderr, flush=True)

    cfg = ScenarioConfig()
    if args.n_pursuers > cfg.n_pursuers_max:
        cfg = cfg.replace(n_pursuers_max=args.n_pursuers)
    try:
        report = run_fuzz(cfg, evader, frames=args.frames, seconds=args.seconds, seed=args.seed,
                          signing_key=os.urandom(32) if args.signed else None, n_pursuers=args.n_pursuers,
                          batch=args.batch, progress=progress)
    except FuzzError as err:
        raise UserError(str(err)) from None
    if args.json:
        print(json.dumps(report.to_dict(), indent=2))
    else:
        print(f"swarm fuzz sitl ({'signed' if report.signed else 'unsigned'} links, seed {args.seed}): "
              f"{report.summary()}")
        print("  refused and counted by the SITL: " + ", ".join(f"{k} {v}" for k, v in sorted(report.refusals.items())))
        for line in report.findings:
            print(f"  FINDING: {line}")
    return 0 if report.ok else 1

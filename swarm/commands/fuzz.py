"""`swarm fuzz sitl` / `swarm fuzz bridge`: hostile MAVLink input against the SITL (over its real sockets) or into
the bridge's telemetry; crashes and state changes."""

from __future__ import annotations

import argparse
import json

from swarm import options


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "fuzz", help="fuzz MAVLink input: the SITL's (random bytes, bad frames, NaN fields, floods, replays) or "
                     "the bridge's telemetry",
        description="Serves a SITL held still (lockstep, vehicles armed in GUIDED, the world waiting for a "
                    "setpoint) and sends it hostile input over TCP in batches; after each batch every link must "
                    "answer a probe and no vehicle or world state may have changed. Prints frames tried, crashes "
                    "and state changes; exits 1 if either is not 0. Kinds: swarm/fuzz/frames.py.")
    sub = p.add_subparsers(dest="target", metavar="TARGET", required=True)
    s = sub.add_parser("sitl", help="fuzz the SITL", description=p.description)
    s.add_argument("--frames", type=options.non_negative_int, default=0, metavar="N",
                   help="stop after N frames (default 0: no limit)")
    s.add_argument("--seconds", type=options.non_negative_seconds, default=60.0, metavar="S",
                   help="stop after S seconds (default 60; 0: only --frames)")
    s.add_argument("--seed", type=options.seed, default=0, help="seed of the input generator (a finding names it)")
    s.add_argument("--signed", action="store_true",
                   help="sign the SITL's links with a fresh random key; adds unsigned, wrongly signed, MAVLink 1 "
                        "and replayed frames")
    s.add_argument("--n-pursuers", type=options.integer(3, int(options.scenario_range("n_pursuers_max")[1])), default=3, metavar="N",
                   help="vehicles served (one with a setpoint, one in LOITER, one waiting, and more)")
    s.add_argument("--batch", type=options.integer(1, options.BATCH_MAX), default=20, metavar="K",
                   help="inputs between state checks")
    s.add_argument("--json", action="store_true", help="print the report as JSON")
    s.set_defaults(func=run)
    b = sub.add_parser(
        "bridge", help="fuzz the bridge's telemetry input",
        description="Flies one lockstep episode twice through a relay, clean and with hostile telemetry injected "
                    "after real frames (broken copies, noise, unknown ids, spoofed sources, NaN fields); the two "
                    "flights must be equal bit for bit and the bridge must not stop. Exits 1 otherwise.")
    b.add_argument("--steps", type=options.positive_int, default=200, metavar="N",
                   help="world steps to fly")
    b.add_argument("--seed", type=options.seed, default=0, help="episode and generator seed")
    b.add_argument("--rate", type=options.number(0, 1, lo_open=True), default=0.3, metavar="P",
                   help="chance of hostile frames after each real one")
    b.add_argument("--n-pursuers", type=options.positive_int, default=3, metavar="N",
                   help="vehicles, at most the scenario's n_pursuers_max")
    b.add_argument("--no-nan", action="store_true", help="leave out telemetry with NaN / infinite fields")
    b.set_defaults(func=run_bridge)


def run(args: argparse.Namespace) -> int:
    import os
    import sys
    import time

    from policies.scripted import evader
    from sim.config import ScenarioConfig
    from swarm.fuzz.sitl import FuzzError, run_fuzz
    from swarm.errors import UserError

    if args.frames == 0 and args.seconds == 0:
        raise UserError("--frames 0 --seconds 0: give --frames N > 0 or --seconds S > 0 (either ends the run)")
    last = [0.0]

    def progress(report) -> None:
        now = time.monotonic()
        if not args.json and now - last[0] >= 5.0:
            last[0] = now
            print(f"  {report.summary()}", file=sys.stderr, flush=True)

    cfg = ScenarioConfig().with_team_size(args.n_pursuers)   # the SITL's fixed team (slots raised to N if more)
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


def run_bridge(args: argparse.Namespace) -> int:
    from policies.scripted import evader, pursuers
    from sim.config import ScenarioConfig
    from swarm.common import with_team_size_arg
    from swarm.fuzz.bridge import fuzz_bridge
    from swarm.fuzz.frames import HostileTelemetry

    cfg = with_team_size_arg(ScenarioConfig(), "--n-pursuers", args.n_pursuers)
    kinds = tuple(k for k in HostileTelemetry.KINDS if not (args.no_nan and k == "nan_telemetry"))
    r = fuzz_bridge(cfg, pursuers, evader, args.steps, args.seed, args.n_pursuers, args.rate, kinds)
    print(f"swarm fuzz bridge (seed {args.seed}): {r.injected} hostile inputs over {r.steps} steps "
          f"({', '.join(f'{k} {v}' for k, v in sorted(r.by_kind.items()))}): crashes {r.crashes}, state changes "
          f"{r.state_changes}; the bridge counted {r.bad_frames_counted} bad frames and ignored "
          f"{r.ignored_counted} messages of other systems or components")
    for line in r.findings:
        print(f"  FINDING: {line}")
    return 0 if r.ok else 1

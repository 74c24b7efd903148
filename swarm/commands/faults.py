"""`swarm faults`: the whole stack under faults. `swarm faults loss` (success rate against link loss) and
`swarm faults sensors` (success rate clean and under latency, GPS noise, wind, lost messages),
`swarm faults soak` (50 vehicles and the bridge for 10 minutes, memory and latency sampled)."""

from __future__ import annotations

import argparse
import json

from swarm import options

# a 12 x 12 grid 40 m apart is what fits the 500 m battlefield (swarm.bench.fixtures.grid_world places the vehicles)
SOAK_VEHICLES_MAX = 144


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "faults", help="the stack under faults: success rate against link loss; a long soak",
        description="Runs of SITL + fault proxy + bridge (code: swarm/faults/).")
    sub = p.add_subparsers(dest="fault_command", metavar="RUN", required=True)
    loss = sub.add_parser(
        "loss", help="success rate of a policy flown through a lossy, delaying, reordering link",
        description="The same episodes at each loss rate, flown by the bridge through a fault proxy to a SITL "
                    "in real time x F, the bridge at one tick per world step (or --lockstep). The link is set up clean and turns lossy "
                    "when the bridge starts flying. The in-process figure for the same episodes is printed as a "
                    "reference.")
    loss.add_argument("--rates", default="0,0.1,0.2,0.3", type=loss_rates, metavar="P,P,...",
                      help="loss rates, each direction, each in [0, 1]")
    loss.add_argument("--episodes", type=options.episodes, default=10, help="episodes per loss rate")
    loss.add_argument("--seed", type=options.seed, default=2000, help="episode seed (held out from training)")
    loss.add_argument("--pursuers", default=None, metavar="SPEC", help="pursuer policy (default: shipped, else scripted)")
    loss.add_argument("--evader", default="scripted", metavar="SPEC", help="enemy policy")
    loss.add_argument("--n-pursuers", type=options.positive_int, default=None, metavar="N",
                      help="a fixed team of N pursuers (the scenario's n_pursuers_min = n_pursuers_max = N), at "
                           "most its n_pursuers_max (default: drawn from 3..6 per episode)")
    loss.add_argument("--lockstep", action="store_true",
                      help="a lockstep SITL (step timeout --step-timeout) and the bridge ticking on telemetry "
                           "instants instead of real time; under loss the bridge then rarely sees a complete instant")
    loss.add_argument("--speedup", type=options.speedup, default=10.0, metavar="F",
                      help="real time x F (not with --lockstep)")
    loss.add_argument("--mode", choices=["velocity", "acceleration"], default="acceleration",
                      help="setpoints; velocity + yaw is integrated over the bridge's wall-clock period, which is "
                           "only right at speedup 1")
    loss.add_argument("--step-timeout", type=options.positive_seconds, default=0.05, metavar="S",
                      help="lockstep: wall seconds the SITL waits for a lost setpoint before stepping anyway")
    loss.add_argument("--delay", type=options.non_negative_seconds, default=0.005, metavar="S",
                      help="one-way delay (wall s) in flight, at every loss rate")
    loss.add_argument("--jitter", type=options.non_negative_seconds, default=0.01, metavar="S",
                      help="extra random delay (wall s), which reorders frames; lockstep ticks need the frames of "
                           "one instant in order (EXTENDED_SYS_STATE carries no time): use 0 with --lockstep")
    loss.add_argument("--json", metavar="FILE", type=options.output_file,
                      help="also write every episode and the table as JSON")
    loss.set_defaults(func=run_loss)
    sensors = sub.add_parser(
        "sensors", help="capture rate clean and under latency, GPS noise, wind, lost messages, slow telemetry",
        description="The same held-out episodes flown by the bridge through a lockstep SITL, clean and under "
                    "each condition of the SITL's imperfect world (sim.sitl.air; swarm sitl --help lists the "
                    "knobs): latency 200 ms; GPS noise 1 m / 0.3 m/s; wind 2 m/s (direction drawn per episode) + "
                    "0.5 m/s gusts; 10%% of telemetry and setpoints lost; 10%% duplicated; telemetry at 1 Hz; and "
                    "all of latency, noise, wind and loss at once; and a 0.5 m/s breeze alone and in place of the wind in 'all' (the paper's pursuers fly 1-2.5 m/s). Prints one row per condition with its share of "
                    "the clean capture rate and a paired (McNemar) test against clean (code: swarm/faults/sensors.py).")
    sensors.add_argument("--conditions", default="clean,latency,noise,wind,loss,duplicate,slow,all",
                         type=sensor_conditions, metavar="C,C,...",
                         help="conditions to fly (clean always first): clean, latency, noise, wind, loss, duplicate, "
                              "slow, all, breeze (0.5 m/s wind), all-breeze (all with the breeze for the wind)")
    sensors.add_argument("--episodes", type=options.episodes, default=50, help="episodes per condition")
    sensors.add_argument("--seed", type=options.seed, default=2000, help="episode seed (held out from training)")
    sensors.add_argument("--pursuers", default=None, metavar="SPEC", help="pursuer policy (default: shipped, else scripted)")
    sensors.add_argument("--evader", default="scripted", metavar="SPEC", help="enemy policy")
    sensors.add_argument("--n-pursuers", type=options.positive_int, default=None, metavar="N",
                         help="a fixed team of N pursuers (the scenario's n_pursuers_min = n_pursuers_max = N), at "
                           "most its n_pursuers_max (default: drawn from 3..6 per episode)")
    sensors.add_argument("--json", metavar="FILE", type=options.output_file,
                         help="also write every episode and the table as JSON")
    sensors.set_defaults(func=run_sensors)
    parity = sub.add_parser(
        "parity", help="a policy in-process and through MAVLink on the same episodes: how far they drift",
        description="Each episode flown by sim.step alone and by the bridge through a lockstep SITL (velocity + yaw "
                    "setpoints), with the largest position difference and the first step it passes 1 mm and 1 m "
                    "(code: swarm/faults/parity.py).")
    parity.add_argument("--episodes", type=options.episodes, default=10, help="episodes")
    parity.add_argument("--seed", type=options.seed, default=2000, help="episode seed")
    parity.add_argument("--pursuers", default=None, metavar="SPEC", help="pursuer policy (default: shipped, else scripted)")
    parity.add_argument("--evader", default="scripted", metavar="SPEC", help="enemy policy")
    parity.add_argument("--n-pursuers", type=options.positive_int, default=None, metavar="N",
                        help="pursuers (default: drawn from 3..6 per episode)")
    parity.add_argument("--json", metavar="FILE", type=options.output_file, help="also write the rows as JSON")
    parity.set_defaults(func=run_parity)
    soak = sub.add_parser(
        "soak", help="SITL with many vehicles and the bridge for a long run; memory and latency over time")
    soak.add_argument("--vehicles", type=options.integer(1, SOAK_VEHICLES_MAX), default=50, metavar="N",
                      help="vehicles served by the SITL")
    soak.add_argument("--seconds", type=options.positive_seconds, default=600.0, metavar="S",
                      help="wall seconds to fly")
    soak.add_argument("--rate", type=options.rate_hz, default=10.0, metavar="HZ", help="bridge control rate")
    soak.add_argument("--sample", type=options.positive_seconds, default=10.0, metavar="S",
                      help="seconds between memory samples")
    soak.add_argument("--json", metavar="FILE", type=options.output_file, help="also write the figures as JSON")
    soak.set_defaults(func=run_soak)


def loss_rates(text: str) -> list[float]:
    """A type: comma-separated loss rates, each in [0, 1]."""
    try:
        return [options.fraction(x) for x in text.split(",")]
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated numbers, each in [0, 1]") from None


def sensor_conditions(text: str) -> list[str]:
    """A type: comma-separated condition names of swarm.faults.sensors.CONDITIONS; clean first, once each."""
    from swarm.faults.sensors import CONDITIONS

    known = tuple(CONDITIONS)
    names = [x.strip() for x in text.split(",") if x.strip()]
    bad = [x for x in names if x not in known]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated names from {', '.join(known)}")
    return ["clean"] + [x for x in dict.fromkeys(names) if x != "clean"]


def run_sensors(args: argparse.Namespace) -> int:
    from swarm.faults.loss import in_process_reference
    from swarm.faults.sensors import TARGET_SHARE, as_json, fly_episode, summarise, table

    cfg, spec, pursuers, evader = _policies(args)
    print(f"swarm faults sensors: pursuers={spec} evader={args.evader}, {args.episodes} episodes per condition, "
          f"seed {args.seed}, lockstep SITL, conditions {', '.join(args.conditions)}", flush=True)
    ref = in_process_reference(cfg, pursuers, evader, args.seed, args.episodes)
    print(f"  in-process (no MAVLink): captured {ref.captured}/{ref.episodes}", flush=True)
    results = []
    for condition in args.conditions:
        for k in range(args.episodes):
            r = fly_episode(cfg, pursuers, evader, args.seed, k, condition)
            results.append(r)
            extra = ", ".join(f"{v} {name.replace('_', ' ')}" for name, v in r.air.items() if v)
            print(f"  {condition:9s} episode {k:3d}: {r.outcome:11s} after {r.steps:4d} steps, {r.pursuers} "
                  f"pursuers ({r.lost_pursuers} lost), {r.ticks} ticks ({r.missed_ticks} missed), {r.wall_s:.1f} s"
                  + (f"; {extra}" if extra else "") + (f"; {r.error}" if r.error else ""), flush=True)
    rows = summarise(results, args.seed)
    print()
    print(table(rows, (ref.captured, ref.episodes)))
    combined = next((r for r in rows if r.condition == "all"), None)
    if combined is not None and combined.share_of_clean is not None:
        verdict = "met" if combined.share_of_clean >= TARGET_SHARE else "NOT met"
        print(f"\ntarget: all conditions at once keep >= {TARGET_SHARE:.0%} of the clean capture rate: "
              f"{combined.share_of_clean:.0%} ({verdict})")
    if args.json:
        with _create(args.json) as f:
            json.dump(as_json(rows, results), f, indent=2)
    return 0


def _policies(args: argparse.Namespace):
    """(scenario, pursuer spec, pursuer policy, enemy policy) of a fault run: the default scenario with --n-pursuers
    as its fixed team, --pursuers (default: the shipped policy) and --evader loaded, torch on one thread."""
    from policies.loader import default_spec
    from sim.config import ScenarioConfig
    from swarm.common import load_policy_arg, one_torch_thread, with_team_size_arg

    one_torch_thread()          # these runs fly a policy tick by tick
    cfg = with_team_size_arg(ScenarioConfig(), "--n-pursuers", args.n_pursuers)
    spec = args.pursuers or default_spec("pursuers")
    return cfg, spec, load_policy_arg(spec, cfg, "pursuers"), load_policy_arg(args.evader, cfg, "evader")


def _create(path: str):
    """`path` opened for writing, its missing folders made (--json FILE was checked at parse time)."""
    from pathlib import Path

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return open(path, "w")


def run_loss(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from swarm.faults.loss import fly_episode, in_process_reference, summarise

    rates = args.rates
    cfg, spec, pursuers, evader = _policies(args)
    clock = (f"lockstep, step timeout {args.step_timeout:g} s" if args.lockstep
             else f"real time x{args.speedup:g}")
    print(f"swarm faults loss: pursuers={spec} evader={args.evader}, {args.episodes} episodes per rate, seed "
          f"{args.seed}, {args.mode} setpoints, SITL {clock}, delay {args.delay:g} s + jitter {args.jitter:g} s in flight")
    ref = in_process_reference(cfg, pursuers, evader, args.seed, args.episodes)
    print(f"  in-process (no MAVLink): captured {ref.captured}/{ref.episodes}")
    results = []
    for rate in rates:
        for k in range(args.episodes):
            r = fly_episode(cfg, pursuers, evader, args.seed, k, rate, args.speedup, args.delay, args.jitter,
                            realtime=not args.lockstep, step_timeout_s=args.step_timeout,
                            mode=args.mode)
            results.append(r)
            print(f"  loss {rate:4.0%} episode {k:3d}: {r.outcome:11s} after {r.steps:4d} steps, {r.pursuers} "
                  f"pursuers ({r.lost_pursuers} lost), {r.ticks} ticks ({r.missed_ticks} missed), "
                  f"{r.dropped}/{r.frames} frames dropped, "
                  + (f"{r.step_timeouts} steps without every setpoint, " if args.lockstep else "")
                  + f"{r.wall_s:.1f} s" + (f"; {r.error}" if r.error else ""),
                  flush=True)
    rows = summarise(results)
    print("\n| loss (each way) | episodes | captured | success | 95% CI | outcomes | frames dropped | errors |")
    print("|---:|---:|---:|---:|---|---|---:|---:|")
    print(f"| in-process | {ref.episodes} | {ref.captured} | {ref.captured / ref.episodes:.0%} | "
          f"[{ref.ci95[0]:.0%}, {ref.ci95[1]:.0%}] | | | |")
    for row in rows:
        outcomes = ", ".join(f"{k} {v}" for k, v in sorted(row.outcomes.items()))
        print(f"| {row.loss:.0%} | {row.episodes} | {row.captured} | {row.captured / row.episodes:.0%} | "
              f"[{row.ci95[0]:.0%}, {row.ci95[1]:.0%}] | {outcomes} | {row.dropped_share:.1%} | {row.errors} |")
    if args.json:
        with _create(args.json) as f:
            json.dump({"reference": asdict(ref), "rows": [asdict(r) for r in rows],
                       "episodes": [asdict(r) for r in results]}, f, indent=2)
    return 0


def run_parity(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from swarm.faults.parity import compare, table

    cfg, spec, pursuers, evader = _policies(args)
    print(f"swarm faults parity: pursuers={spec} evader={args.evader}, {args.episodes} episodes of seed "
          f"{args.seed}, in-process vs through MAVLink (lockstep)", flush=True)
    rows = []
    for k in range(args.episodes):
        r = compare(cfg, pursuers, evader, args.seed, k)
        rows.append(r)
        print(f"  episode {k:3d}: in-process {r.outcome_in_process} @ {r.steps_in_process}, MAVLink "
              f"{r.outcome_mavlink} @ {r.steps_mavlink}, first tick {r.first_tick_error_m:.1e} m, largest "
              f"{r.max_error_m:.2g} m", flush=True)
    print()
    print(table(rows))
    if args.json:
        with _create(args.json) as f:
            json.dump([asdict(r) | {"first_step_over_m": {str(k): v for k, v in r.first_step_over_m.items()}}
                       for r in rows], f, indent=2)
    return 0


def run_soak(args: argparse.Namespace) -> int:
    from swarm.faults.soak import soak

    print(f"swarm faults soak: {args.vehicles} vehicles (SITL child process, real time), bridge at {args.rate:g} Hz "
          f"for {args.seconds:g} s", flush=True)
    result = soak(args.vehicles, args.seconds, args.rate, args.sample, say=lambda s: print(s, flush=True))
    lat = result["latency_ms"]
    mem = result["memory"]
    print(f"swarm faults soak: {result['ended']}; {result['ticks']} ticks, {result['missed_ticks']} missed, lost "
          f"{result['lost'] or 'none'}; latency p50 {lat['p50']:.2f} ms p99 {lat['p99']:.2f} ms max {lat['max']:.1f} ms")
    if mem:
        print(f"  bridge RSS {mem[0]['bridge_rss_mib']} -> {mem[-1]['bridge_rss_mib']} MiB, SITL RSS "
              f"{mem[0]['sitl_rss_mib']} -> {mem[-1]['sitl_rss_mib']} MiB over {mem[-1]['t_s']} s")
    for row in result["latency_by_minute_ms"]:
        print(f"  minute {row['minute']:2d}: p50 {row['p50']:.2f} ms, p99 {row['p99']:.2f} ms")
    if args.json:
        with _create(args.json) as f:
            json.dump(result, f, indent=2)
    return 0

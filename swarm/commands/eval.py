"""`swarm eval`: success rate of a pursuit policy against an enemy policy on held-out seeds."""

from __future__ import annotations

import argparse
import json
import sys

from swarm import options
from swarm.cluster import add_ray_args, open_pool
from swarm.common import add_scenario_args, load_policy_arg, scenario_from_args


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "eval", help="evaluate pursuers against an enemy: success rate with a 95%% Wilson interval",
        description="Fly N episodes (vectorised, one batched world) and report the capture (success) rate, the "
                    "defended rate (no breach by the time limit), breach rate, mean time to capture and losses, "
                    "overall and per team size. Episode i of seed S is the same whatever the batch size.")
    p.add_argument("--pursuers", "--policy", dest="pursuers", default=None, metavar="SPEC",
                   help="scripted | hunting | guard | corner | pretrained | PATH.pt | module:function (default: the shipped "
                        "policy if there is one, else scripted)")
    p.add_argument("--evader", default="scripted", metavar="SPEC",
                   help="scripted | planning | feinting | PATH.pt | module:function; append +safety to fly it through "
                        "the enemy's safety layer (policies.safety), e.g. policies/pretrained/cotrained_evader.pt+safety; "
                        "suite: every reference enemy (policies.enemies.suite) on the same episodes, one row each, "
                        "the worst case the headline")
    p.add_argument("--episodes", type=options.episodes, default=500, help="episodes to fly")
    p.add_argument("--seed", type=options.seed, default=1000,
                   help="evaluation seed (training uses other seeds: keep evaluation seeds held out)")
    p.add_argument("--batch", type=options.batch, default=500,
                   help="episodes flown at once (with --ray: each batch is one worker's task)")
    p.add_argument("--paired-with", metavar="SPEC",
                   help="also fly this pursuit policy on the same episodes and report how often only one of the "
                        "two captured, with the exact McNemar p-value (e.g. --paired-with scripted)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--out", metavar="DIR", type=options.output_dir,
                   help="run folder for report.json and run.mcap (default runs/eval-<time>)")
    p.add_argument("--no-log", action="store_true", help="write no run folder")
    p.add_argument("--air", type=air_condition, metavar="CONDITION",
                   help="fly in the imperfect world, in-process (sim.air): a condition of swarm faults sensors "
                        "(latency, noise, wind, loss, all, breeze, all-breeze), the wind's direction drawn per "
                        "episode; the pursuers fly in the air mass, as the bridge flies vehicles that report their "
                        "wind (default: still air, perfect sensors)")
    p.add_argument("--no-wind-estimate", action="store_true",
                   help="with --air: fly over the ground, as the bridge does when no vehicle reports its wind")
    add_scenario_args(p)
    add_ray_args(p, "the episodes, --batch at a time per worker")
    p.set_defaults(func=run)


def air_condition(name: str):
    """A type: a condition of `swarm.faults.sensors.CONDITIONS` that `sim.air` models, as its AirRanges."""
    from sim.air import AirRanges
    from swarm.faults.sensors import CONDITIONS

    modelled = {k for k, spec in CONDITIONS.items() if spec.keys() <= {f for f in AirRanges.__dataclass_fields__}}
    if name not in CONDITIONS:
        raise argparse.ArgumentTypeError(f"{name!r}: expected one of {', '.join(sorted(CONDITIONS))}")
    if name not in modelled:
        raise argparse.ArgumentTypeError(f"{name!r} (duplicated or slow telemetry) is modelled by the SITL only: "
                                         f"swarm faults sensors --conditions clean,{name}; in-process: "
                                         f"{', '.join(sorted(modelled))}")
    return name, AirRanges.from_dict(CONDITIONS[name])


def run(args: argparse.Namespace) -> int:
    import functools
    from dataclasses import asdict

    from tqdm import tqdm

    from policies.loader import default_spec
    from sim.evaluate import Rate, paired_capture, run_episodes, summarise
    from sim.world import Outcome
    from swarm.cli import UserError

    if args.episodes < 1:
        raise UserError(f"--episodes {args.episodes}: must be at least 1")
    if args.batch < 1:
        raise UserError(f"--batch {args.batch}: must be at least 1")
    cfg = scenario_from_args(args)
    air = None
    if args.air is not None:
        import dataclasses

        air = args.air[1] if not args.no_wind_estimate else dataclasses.replace(args.air[1], wind_aware=False)
        if args.evader == "suite" or args.ray:
            raise UserError("--air flies one enemy in this process: not with --evader suite or --ray")
        try:
            air.check(cfg)
        except ValueError as err:
            raise UserError(str(err)) from None
    elif args.no_wind_estimate:
        raise UserError("--no-wind-estimate goes with --air CONDITION")
    pursuer_spec = args.pursuers or default_spec("pursuers")
    pursuers = load_policy_arg(pursuer_spec, cfg, "pursuers")
    baseline = load_policy_arg(args.paired_with, cfg, "pursuers") if args.paired_with else None
    if args.evader == "suite":           # the reference enemy suite: every member on the same episodes
        from swarm.eval_suite import run_suite
        return run_suite(args, cfg, pursuer_spec, pursuers, baseline)
    evader = load_policy_arg(args.evader, cfg, "evader")
    pool = open_pool(args)
    episodes = pool.run_episodes if pool is not None else functools.partial(run_episodes, air=air)   # --air: no pool
    batches = -(-args.episodes // args.batch)
    if pool is not None and batches < pool.n_workers:
        print(f"ray: {batches} batch(es) of up to {args.batch} episodes for {pool.n_workers} workers; pass a "
              f"smaller --batch to use them all", file=sys.stderr)
    try:
        with tqdm(total=args.episodes, desc="episodes", unit="ep", disable=args.json, leave=False) as bar:
            results = episodes(cfg, pursuers, evader, args.episodes, args.seed, batch_size=args.batch,
                               progress=bar.update)
        if baseline is not None:
            with tqdm(total=args.episodes, desc=f"episodes ({args.paired_with})", unit="ep", disable=args.json,
                      leave=False) as bar:
                base = episodes(cfg, baseline, evader, args.episodes, args.seed, batch_size=args.batch,
                                progress=bar.update)
    finally:
        if pool is not None:
            pool.close()
    report = summarise(cfg, results, args.seed)
    body = report.to_dict()
    body["pursuers"], body["evader"] = pursuer_spec, args.evader
    if air is not None:
        body["air"] = {"condition": args.air[0], **air.to_dict()}
    if baseline is not None:
        paired = paired_capture(results["outcome"] == Outcome.CAPTURED, base["outcome"] == Outcome.CAPTURED)
        body["paired"] = {"baseline": args.paired_with, "both": paired["both"],
                          "only_pursuers": paired["only_a"], "only_baseline": paired["only_b"],
                          "neither": paired["neither"], "mcnemar_p": paired["mcnemar_p"],
                          "baseline_success": asdict(Rate.of(paired["both"] + paired["only_b"], paired["episodes"]))}
    if not args.no_log:
        folder = _write(args, cfg, body, pursuer_spec)
        if not args.json:
            print(f"report: {folder / 'report.json'}  log: {folder / 'run.mcap'}")
    if args.json:
        print(json.dumps(body, indent=2, default=float))
        return 0
    print(f"pursuers {pursuer_spec} vs evader {args.evader}: {report.episodes} episodes, seed {args.seed}, "
          f"speed ratio {cfg.speed_ratio:g}, {cfg.n_nfz} NFZs")
    if air is not None:
        print(f"  in the air: {args.air[0]} ({air.describe()}), "
              + ("over the ground (no wind estimate)" if not air.wind_aware else "flown in the air mass"))
    print(f"  success (captured)  {report.success}")
    print(f"  defended (no breach){report.defended}")
    print(f"  breach              {report.breach}")
    print(f"  timeout             {report.timeout}")
    print(f"  enemy lost          {report.evader_lost}")
    ttc = report.mean_time_to_capture_s
    print(f"  mean time to capture {ttc:.1f} s" if ttc is not None else "  mean time to capture: no captures")
    print(f"  pursuers lost per episode {report.mean_pursuers_lost:.2f}")
    print("  by team size:  n  success                 defended")
    for size, r in report.by_team_size.items():
        s, d = r["success"], r["defended"]
        print(f"                 {size}  {100 * s['rate']:5.1f}% [{100 * s['ci95'][0]:5.1f}, {100 * s['ci95'][1]:5.1f}]"
              f"  {100 * d['rate']:5.1f}% ({r['episodes']} ep)")
    if baseline is not None:
        pr = body["paired"]
        b = pr["baseline_success"]
        print(f"  paired with {args.paired_with} on the same episodes: it captured {b['count']}/{b['episodes']}; "
              f"only {pursuer_spec} {pr['only_pursuers']}, only {args.paired_with} {pr['only_baseline']}, both "
              f"{pr['both']}, neither {pr['neither']}; exact McNemar p = {pr['mcnemar_p']:.3f}")
    return 0


def _write(args, cfg, body: dict, pursuer_spec: str):
    from swarm.common import write_eval_run

    rows = [{"team_size": k, **{m: (v[m]["rate"] if isinstance(v[m], dict) else v[m])
                                for m in ("success", "defended", "breach")}, "episodes": v["episodes"]}
            for k, v in body["by_team_size"].items()]
    return write_eval_run(args, cfg, body, pursuer_spec, "eval", rows)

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
                   help="scripted | hunting | pretrained | PATH.pt | module:function (default: the shipped policy if "
                        "there is one, else scripted)")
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
    add_scenario_args(p)
    add_ray_args(p, "the episodes, --batch at a time per worker")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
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
    pursuer_spec = args.pursuers or default_spec("pursuers")
    pursuers = load_policy_arg(pursuer_spec, cfg, "pursuers")
    baseline = load_policy_arg(args.paired_with, cfg, "pursuers") if args.paired_with else None
    if args.evader == "suite":           # the reference enemy suite: every member on the same episodes
        from swarm.eval_suite import run_suite
        return run_suite(args, cfg, pursuer_spec, pursuers, baseline)
    evader = load_policy_arg(args.evader, cfg, "evader")
    pool = open_pool(args)
    episodes = pool.run_episodes if pool is not None else run_episodes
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

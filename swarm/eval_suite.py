"""`swarm eval --evader suite`: the pursuit against every member of the reference enemy suite
(`policies.enemies.suite`) on the same episodes, a table with one row per member and the worst case as the headline.
`--paired-with SPEC` flies that pursuit against each member on the same episodes too (paired counts, McNemar p)."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict


def run_suite(args: argparse.Namespace, cfg, pursuer_spec: str, pursuers, baseline) -> int:
    """Fly, print (or --json) and log the suite for `swarm eval`; `baseline` is the --paired-with pursuit or None."""
    from tqdm import tqdm

    from policies.enemies.suite import (SUITE, SUITE_SPEC, captured, fly_suite, member_names, most_breached,
                                        summarise_suite)
    from sim.evaluate import Rate, paired_capture
    from swarm.cluster import open_pool
    from swarm.common import load_policy_arg

    pool = open_pool(args)
    run = pool.run_episodes if pool is not None else _local_run()
    bars = []

    def progress(label: str):            # one bar per member, closed when the next one starts
        for bar in bars:
            bar.close()
        bars[:] = [tqdm(total=args.episodes, desc=f"episodes ({label})", unit="ep", disable=args.json, leave=False)]
        return bars[0].update

    try:
        results = fly_suite(cfg, pursuers, args.episodes, args.seed, batch_size=args.batch,
                            load=load_policy_arg, run=run, progress=progress)
        base = None
        if baseline is not None:
            base = fly_suite(cfg, baseline, args.episodes, args.seed, batch_size=args.batch,
                             load=load_policy_arg, run=run, progress=lambda n: progress(f"{args.paired_with} vs {n}"))
    finally:
        for bar in bars:
            bar.close()
        if pool is not None:
            pool.close()
    suite = summarise_suite(cfg, results, args.seed)
    members = {}
    for spec, name in zip(SUITE, member_names()):
        body = suite["members"][name].to_dict()
        body.pop("config")
        body["evader"] = spec
        if base is not None:
            p = paired_capture(captured(results[name]), captured(base[name]))
            body["paired"] = {"baseline": args.paired_with, "both": p["both"], "only_pursuers": p["only_a"],
                              "only_baseline": p["only_b"], "neither": p["neither"], "mcnemar_p": p["mcnemar_p"],
                              "baseline_success": asdict(Rate.of(p["both"] + p["only_b"], p["episodes"]))}
        members[name] = body
    worst = suite["worst"]
    report = {"pursuers": pursuer_spec, "evader": SUITE_SPEC, "episodes": args.episodes, "seed": args.seed,
              "suite": member_names(), "worst": worst, "worst_success": members[worst]["success"],
              "most_breached": most_breached(suite["members"]), "members": members, "config": cfg.to_dict()}
    if not args.no_log:
        folder = _write(args, cfg, report, pursuer_spec)
        if not args.json:
            print(f"report: {folder / 'report.json'}  log: {folder / 'run.mcap'}")
    if args.json:
        print(json.dumps(report, indent=2, default=float))
        return 0
    print(_table(report, cfg, args))
    return 0


def _local_run():
    from sim.evaluate import run_episodes
    return run_episodes


def _pct(r: dict) -> str:
    return f"{100 * r['rate']:5.1f}%"


def _table(report: dict, cfg, args) -> str:
    lines = [f"pursuers {report['pursuers']} vs the reference enemy suite ({len(report['suite'])} enemies): "
             f"{report['episodes']} episodes each (the same ones), seed {report['seed']}, speed ratio "
             f"{cfg.speed_ratio:g}, {cfg.n_nfz} NFZs"]
    width = max(len(n) for n in report["suite"])
    paired = args.paired_with is not None
    head = (f"  {'enemy':<{width}}  {'capture [95% CI] (count)':<31} {'breach':>7} {'timeout':>7} {'lost':>6}"
            f" {'t capture':>9} {'p. lost':>7}  capture by team size")
    if paired:
        head += f"   | {args.paired_with}: capture, only this / only it, p"
    lines.append(head)
    for name in report["suite"]:
        m = report["members"][name]
        lo, hi = m["success"]["ci95"]
        cap = f"{100 * m['success']['rate']:5.1f}% [{100 * lo:5.1f}, {100 * hi:5.1f}] ({m['success']['count']}/{m['episodes']})"
        ttc = m["mean_time_to_capture_s"]
        sizes = ", ".join(f"{n}v1 {100 * v['success']['rate']:.0f}%" for n, v in m["by_team_size"].items())
        row = (f"  {name:<{width}}  {cap:<31} {_pct(m['breach']):>7} {_pct(m['timeout']):>7} "
               f"{_pct(m['evader_lost']):>6} {('%.1f s' % ttc) if ttc is not None else '-':>9} "
               f"{m['mean_pursuers_lost']:7.2f}  {sizes}")
        if paired:
            p = m["paired"]
            row += (f"   | {_pct(p['baseline_success'])}, {p['only_pursuers']} / {p['only_baseline']}, "
                    f"p = {p['mcnemar_p']:.3f}")
        lines.append(row)
    w = report["members"][report["worst"]]
    lo, hi = w["success"]["ci95"]
    lines.append(f"  WORST CASE: {report['worst']}: capture {100 * w['success']['rate']:.1f}% "
                 f"[{100 * lo:.1f}, {100 * hi:.1f}] ({w['success']['count']}/{w['episodes']}), breach "
                 f"{100 * w['breach']['rate']:.1f}%")
    b = report["members"][report["most_breached"]]["breach"]
    lines.append(f"  MOST BREACHED: {report['most_breached']}: breach {100 * b['rate']:.1f}% "
                 f"[{100 * b['ci95'][0]:.1f}, {100 * b['ci95'][1]:.1f}] ({b['count']}/{report['episodes']}): "
                 f"the PA's worst case")
    return "\n".join(lines)


def _write(args, cfg, report: dict, pursuer_spec: str):
    from swarm.common import write_eval_run

    rows = [{"enemy": name, **{k: m[k]["rate"] for k in ("success", "defended", "breach")},
             "episodes": m["episodes"], "worst": name == report["worst"]}
            for name, m in report["members"].items()]
    return write_eval_run(args, cfg, report, pursuer_spec, "eval suite", rows)

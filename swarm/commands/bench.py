"""`swarm bench TARGET`: performance figures (sim, sitl, log, bridge, rollout, train, enemies), each against a
reference measured in the same run. Each target's code is a module of swarm/bench/; this module only dispatches,
importing lazily."""

from __future__ import annotations

import argparse
import importlib

# target -> (module, function); each function takes json_out: bool and returns a dict of figures.
TARGETS = {
    "sim": ("swarm.bench.sim", "run_bench_sim"),
    "sitl": ("swarm.bench.sitl", "run_bench_sitl"),
    "log": ("swarm.bench.log", "run_bench_log"),      # message rates + a lockstep SITL + bridge run, logged or not
    "bridge": ("swarm.bench.bridge", "run_bench_bridge"),
    "rollout": ("swarm.bench.rollout", "run_bench_rollout"),   # the batch-invariant actor forward vs the old one
    "train": ("swarm.bench.train", "run_bench_train"),       # the FastTD3 learner vs the world's own step rate
    "enemies": ("swarm.bench.enemies", "run_bench_enemies"),  # one step of each reference enemy vs the world's
}
TAKES_ARGS = {"train"}      # targets whose function takes the parsed arguments (their options below)


def register(subparsers) -> None:
    p = subparsers.add_parser("bench", help="measure performance (sim | sitl | log | bridge | rollout | train | "
                                            "enemies)",
                              description="Run one benchmark and print its figures (or JSON with --json).")
    p.add_argument("target", choices=sorted(TARGETS), help="what to measure")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    from swarm.bench.train import add_arguments
    add_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from swarm.cli import UserError

    module_name, fn_name = TARGETS[args.target]
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        if err.name and module_name.startswith(err.name):
            raise UserError(f"bench {args.target}: {module_name} is not built yet") from None
        raise
    if args.target in TAKES_ARGS:
        getattr(module, fn_name)(args)
    else:
        getattr(module, fn_name)(json_out=args.json)
    return 0

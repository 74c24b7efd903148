"""`swarm experiment paper`: the paper's comparison (Fig. 19, Fig. 20) on our world.
`swarm experiment ablation`: TD3, GA-TD3, GM-TD3, GM-TD3 without MMD or the stable mutation, and IPPO, at equal
wall-clock, against the reference enemy suite.

    swarm experiment paper --reduced                 # a quick look: 1 seed, 400 episodes, 60 eval episodes
    swarm experiment paper --seeds 0 1 2 --episodes 3000 --eval-episodes 500
    swarm experiment paper --config policies/pretrained/residual_hunting_three_enemies_comparison.toml \\
        --seeds 1 2 --eval-evaders scripted policies/pretrained/cotrained_evader.pt+safety    # a table per enemy

Trains TD3, GA-TD3 and GM-TD3 with the same episode budget for each seed (runs cached under --runs), evaluates
each run's pursuer policy and the scripted pursuit baseline at several speed ratios on held-out seeds, and writes
`fig19_success_vs_episodes.png`, `fig20_success_vs_speed_ratio.png` and `EXPERIMENT_PAPER.md` into --out.
With --config the runs train against the config's enemy (its `evader`, `more_evaders`, ...) unless --evader says
otherwise; --eval-evaders evaluates every run and baseline against each enemy listed, one table and one panel
each, with every algorithm paired with the last (GM-TD3) on the same episodes.

    swarm experiment ablation --reduced              # 1 seed, 8 min per run, 100 episodes per cell, ratios 1.4 2 4
    swarm experiment ablation                        # 6 arms x 3 seeds x 20 min, 500 episodes per cell (hours)
    swarm experiment ablation --arms gm-td3 ga-td3 td3 --minutes 12 --seeds 0   # one lane; another lane may run
                                                     # the other arms beside it into the same --runs
    swarm experiment ablation --arms td3 gm-td3 td3+suite gm-td3+suite   # +suite: trained against the
                                                     # planning and feinting attackers too

The ablation trains every arm from a random start for the same --minutes of wall-clock (policies/ablation.py:
the five TD3-family arms are one config, policies/pretrained/gm_td3_scratch.toml, with other [evo] switches; ippo
is policies/pretrained/ippo.toml), then flies each run's actor, the hunting pursuit and the default pursuit against
every member of the reference enemy suite at every ratio on held-out test episodes, and writes ABLATION.md (the
worst case over the suite per ratio, paired McNemar steps, every member), ablation.json and three plots into --out.
Runs and evaluations are cached in --runs, so a stopped ablation resumes.
"""

from __future__ import annotations

import argparse
import dataclasses

from swarm import options
from swarm.commands.train import ALGOS

# policies.ablation.ARMS, spelled out so that building the parser does not import torch (tests/test_cli_errors.py
# checks the two agree)
ARMS = ("td3", "ga-td3", "gm-td3", "gm-td3-no-mmd", "gm-td3-no-stable-mutation", "ippo", "td3+suite",
        "ga-td3+suite", "gm-td3+suite")
DEFAULT_ARMS = ARMS[:6]
PAPER_ONLY = ("algos", "episodes", "evader", "eval_evaders", "config")
ABLATION_ONLY = ("arms", "minutes", "baselines")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("experiment",
                              help="reproduce the paper's comparisons (plots + table into runs/experiment/)",
                              description=__doc__, formatter_class=options.RawDescriptionDefaultsOnceFormatter)
    # The defaults named below are ExperimentConfig's (and .reduced()'s); tests/test_cli_errors.py checks them
    p.add_argument("name", choices=["paper", "ablation"], help="which experiment")
    p.add_argument("--reduced", action="store_true", help="a quick, small version")
    p.add_argument("--algos", nargs="+", choices=ALGOS, help="paper: algorithms (default all three)")
    p.add_argument("--arms", nargs="+", choices=ARMS, help="ablation: arms (default the first six; "
                   "ARM+suite: the same learner trained against the suite's attackers too)")
    p.add_argument("--minutes", type=options.number(lo=0.0, hi=24 * 60.0, lo_open=True), metavar="MIN",
                   help="ablation: wall-clock minutes per run, the same for every arm (default 20; --reduced 8)")
    p.add_argument("--baselines", nargs="+", metavar="SPEC",
                   help="ablation: pursuits flown beside the arms (default hunting guard corner pretrained: the hand-written "
                        "pursuits and the shipped pursuer policy)")
    p.add_argument("--seeds", nargs="+", type=options.seed, metavar="SEED",
                   help="training seeds (default 0 1 2; --reduced 0)")
    p.add_argument("--episodes", type=options.episodes, metavar="N",
                   help="paper: training episodes per run (default 3000; --reduced 400)")
    p.add_argument("--evader", metavar="SPEC",
                   help="enemy during training: scripted | td3 (co-trained) | PATH of a frozen enemy actor "
                        "(default: the --config's, else scripted)")
    p.add_argument("--eval-evaders", nargs="+", metavar="SPEC",
                   help="evaluate against each of these enemies (scripted | PATH | PATH+safety | module:function; "
                        "default: the enemy of training, the scripted one for a frozen enemy)")
    p.add_argument("--ratios", nargs="+", type=options.scenario_field("speed_ratio"), metavar="R",
                   help="speed ratios to evaluate (default 1 1.4 2 3 4; --reduced 1.4 2 4); "
                        "ablation: 1.4 2 3 4, --reduced 1.4 2 4")
    p.add_argument("--eval-episodes", type=options.episodes, metavar="N",
                   help="evaluation episodes per run and ratio (default 200; --reduced 60); ablation: per run, "
                        "suite member and ratio, 500, --reduced 100")
    p.add_argument("--config", type=options.existing_file, metavar="FILE",
                   help="TOML training config shared by every run")
    p.add_argument("--scenario", type=options.existing_file, metavar="FILE",
                   help="scenario TOML (its keys and [layout]) for every run and evaluation; replaces the "
                        "--config's [scenario] table")
    p.add_argument("--out", type=options.output_dir_path, metavar="DIR",
                   help="where plots and the table go (default runs/experiment/); ablation: runs/ablation/")
    p.add_argument("--runs", type=options.output_dir_path, metavar="DIR",
                   help="where the training runs go (default runs/experiment); ablation: runs/ablation")
    p.set_defaults(func=run)


def build_config(args: argparse.Namespace):
    """The ExperimentConfig: the full or --reduced one with the flags (and --config's training keys) applied."""
    from policies.config import TrainConfig
    from policies.experiment import ExperimentConfig

    exp = ExperimentConfig.reduced() if args.reduced else ExperimentConfig()
    changes = {"algos": tuple(args.algos) if args.algos else None, "seeds": tuple(args.seeds) if args.seeds else None,
               "episodes": args.episodes, "evader": args.evader,
               "eval_evaders": tuple(args.eval_evaders) if args.eval_evaders else None,
               "speed_ratios": tuple(args.ratios) if args.ratios else None, "eval_episodes": args.eval_episodes,
               "out_dir": str(args.out) if args.out else None, "runs_dir": str(args.runs) if args.runs else None}
    exp = dataclasses.replace(exp, **{k: v for k, v in changes.items() if v is not None})
    if args.config:
        train = TrainConfig.load(args.config).to_dict()
        default = TrainConfig().to_dict()
        exp = dataclasses.replace(exp, train=_diff(train, default))
        if args.evader is None:          # the config says what its runs train against
            exp = dataclasses.replace(exp, evader=train["evader"])
    if getattr(args, "scenario", None):
        from swarm.common import load_scenario
        exp = dataclasses.replace(exp, train={**exp.train, "scenario": load_scenario(args.scenario).to_dict()})
    return exp


def _diff(cfg: dict, default: dict) -> dict:
    out = {}
    for k, v in cfg.items():
        if isinstance(v, dict) and isinstance(default.get(k), dict):
            sub = _diff(v, default[k]) if k != "scenario" else v
            if sub:
                out[k] = sub
        elif v != default.get(k) and k not in ("algo", "seed", "episodes", "evader"):
            out[k] = list(v) if isinstance(v, tuple) else v
    return out


def check_config(exp) -> None:
    """What run_experiment would refuse after making its --out folder, refused before: the shared training config,
    each speed ratio with it, the training enemy's files and each --eval-evaders spec."""
    from policies.config import TrainConfig
    from swarm.commands.train import check_files
    from swarm.common import load_policy_arg
    from swarm.errors import UserError

    base = TrainConfig.from_dict({**exp.train, "evader": exp.evader})
    scenario = base.scenario_config()
    for ratio in exp.speed_ratios:
        try:
            scenario.replace(speed_ratio=ratio)
        except ValueError as err:
            raise UserError(f"--ratios {ratio:g}: {err}") from None
    check_files(base, out=None, resume=False)
    for spec in exp.eval_evaders:
        load_policy_arg(spec, scenario, "evader")


def _refuse(args: argparse.Namespace, names: tuple[str, ...], other: str) -> None:
    from swarm.errors import UserError
    given = [f"--{n.replace('_', '-')}" for n in names if getattr(args, n, None) not in (None, False)]
    if given:
        raise UserError(f"{', '.join(given)}: only for `swarm experiment {other}`, not {args.name}")


def build_ablation(args: argparse.Namespace):
    """The AblationConfig: the full or --reduced one with the flags applied."""
    from policies.ablation import AblationConfig

    exp = AblationConfig.reduced() if args.reduced else AblationConfig()
    changes = {"arms": tuple(args.arms) if args.arms else None, "seeds": tuple(args.seeds) if args.seeds else None,
               "minutes": args.minutes, "baselines": tuple(args.baselines) if args.baselines else None,
               "speed_ratios": tuple(args.ratios) if args.ratios else None,
               "eval_episodes": args.eval_episodes, "out_dir": str(args.out) if args.out else None,
               "runs_dir": str(args.runs) if args.runs else None}
    if args.scenario:
        from swarm.common import load_scenario
        changes["scenario"] = load_scenario(args.scenario).to_dict()
    return dataclasses.replace(exp, **{k: v for k, v in changes.items() if v is not None})


def run(args: argparse.Namespace) -> int:
    from policies.checkpoint import CheckpointError
    from policies.experiment import run_experiment
    from policies.loader import PolicySpecError
    from sim.config import ConfigError
    from swarm.cli import UserError
    from swarm.common import load_policy_arg

    if args.name == "ablation":
        from policies.ablation import run_ablation, run_config, scenario_of
        _refuse(args, PAPER_ONLY, "paper")
        try:                 # what the ablation would refuse after hours of training, refused now
            exp = build_ablation(args)
            for arm in exp.arms:
                run_config(exp, arm, exp.seeds[0])
            for spec in exp.baselines:
                load_policy_arg(spec, scenario_of(exp), "pursuers")
        except (ConfigError, CheckpointError, PolicySpecError, ValueError) as err:
            raise UserError(str(err)) from None
        path = run_ablation(exp, log=lambda s: print(s, flush=True))
        print(f"wrote {path}")
        return 0
    _refuse(args, ABLATION_ONLY, "ablation")
    try:
        exp = build_config(args)
        check_config(exp)
        path = run_experiment(exp)
    except (ConfigError, CheckpointError, PolicySpecError) as err:
        raise UserError(str(err)) from None
    print(f"wrote {path}")
    return 0

"""`swarm train`: train pursuers with TD3, GA-TD3 or GM-TD3 (the enemy co-trained by TD3, scripted, or frozen).

    swarm train --algo gm-td3 --episodes 3000 --seed 0 --out runs/gm-td3-s0
    swarm train --out runs/gm-td3-s0 --resume          # continue a killed run (same result as uninterrupted)
    swarm train --algo gm-td3 --ray auto --workers 16   # rollouts on a Ray cluster (docs/SCALING.md)

The run folder gets `config.json`, `metrics.jsonl` (one line per generation), `state.pt` (resumable, every
`checkpoint_every` generations) and actor checkpoints `pursuer.pt` (the champion: of the TD3 actor and the
population's `validation_candidates` fittest, the one that captures most on validation episodes, at every
training speed ratio; `validation_rule`), `pursuer_td3.pt`, `pursuer_elite.pt`, `pursuer_rank2.pt`, ...,
`evader.pt` (co-trained enemy). The config keys (TOML tables [train], [td3], [evo], [imitation], [scenario], and
[air]: the imperfect world every rollout and the validation fly in, drawn per episode, sim/air.py) are documented
in policies/config.py; policies/pretrained/gm_td3.toml is the shipped one, residual_hunting_air.toml one with [air].

    swarm train --config policies/pretrained/gm_td3_scratch.toml   # GM-TD3 from a random start (policies/gm_td3.py)

A config with [gm] / [fast] tables trains GM-TD3 on the FastTD3 core from a random start instead
(`policies.gm_td3`; the budget is env steps, so the same config, seed and CPU kind give the same actor).

    swarm train --config policies/pretrained/ippo.toml --out runs/ippo   # the IPPO baseline (policies/ppo.py)

A config with a [ppo] table trains the IPPO baseline (one shared Gaussian actor, scripted enemy, no curriculum;
`policies.ppo`), also on an env-step budget.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from swarm import options
from swarm.cluster import add_ray_args, open_pool

# policies.config.ALGOS, spelled out so that building the parser does not import torch (tests/test_cli_errors.py
# checks the two agree)
ALGOS = ("td3", "ga-td3", "gm-td3")
THREADS_MAX = 1024          # more torch threads than any machine here has cores is a typo


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("train", help="train pursuers with TD3 / GA-TD3 / GM-TD3 (or the IPPO baseline)",
                              description=__doc__, formatter_class=options.RawDescriptionDefaultsOnceFormatter)
    # The defaults named below are TrainConfig's (a --config file's, when given); tests/test_cli_errors.py checks them
    p.add_argument("--algo", choices=ALGOS, help="algorithm (default gm-td3)")
    p.add_argument("--episodes", type=options.episodes, help="training episodes (default 3000, as in the paper)")
    p.add_argument("--seed", type=options.seed, help="root seed (default 0)")
    p.add_argument("--out", type=options.output_dir_path, metavar="DIR",
                   help="run folder (default runs/<algo>-s<seed>)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument("--config", type=options.existing_file, metavar="FILE",
                   help="TOML training config ([train], [td3], [evo], [scenario], [air] tables; or [gm], [fast], "
                        "[evo]: GM-TD3 from a random start, policies/gm_td3.py; or [ppo]: the IPPO baseline, "
                        "policies/ppo.py)")
    p.add_argument("--scenario", type=options.existing_file, metavar="FILE",
                   help="scenario TOML (its keys and [layout]); replaces the config's [scenario] table")
    p.add_argument("--evader", metavar="SPEC",
                   help="td3 (co-trained) | scripted | PATH of an enemy actor checkpoint (PATH+safety: flown through "
                        "the enemy's safety layer, policies.safety) (default td3)")
    p.add_argument("--population", type=options.integer(2, options.BATCH_MAX), metavar="K",
                   help="population size K (GA-TD3 / GM-TD3; default 8)")
    p.add_argument("--grad-steps", type=options.non_negative_int, metavar="N",
                   help="TD3 gradient steps per generation (default 400)")
    p.add_argument("--threads", type=options.integer(1, THREADS_MAX), metavar="N", help="torch threads (default 1)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_ray_args(p, "each generation's rollouts (the learner stays in this process)")
    p.set_defaults(func=run)


def build_config(args: argparse.Namespace):
    """The TrainConfig: --config (or a resumed run's config.json) with the flags applied, validated."""
    from policies.config import TrainConfig

    out = args.out
    if args.config:
        cfg = TrainConfig.load(args.config)
    elif args.resume and out and (out / "config.json").exists():
        cfg = TrainConfig.from_dict(json.loads((out / "config.json").read_text()), where=str(out / "config.json"))
    else:
        cfg = TrainConfig()
    flags = {"algo": args.algo, "episodes": args.episodes, "seed": args.seed, "evader": args.evader,
             "grad_steps_per_generation": args.grad_steps, "torch_threads": args.threads}
    cfg = dataclasses.replace(cfg, **{k: v for k, v in flags.items() if v is not None})
    if getattr(args, "scenario", None):
        from swarm.common import load_scenario
        cfg = dataclasses.replace(cfg, scenario=load_scenario(args.scenario).to_dict())
    if args.population is not None:
        cfg = dataclasses.replace(cfg, evo=dataclasses.replace(cfg.evo, population_size=args.population))
    TrainConfig.from_dict(cfg.to_dict())  # validate the merged config
    return cfg


def check_files(cfg, out: Path | None, resume: bool) -> None:
    """UserError for a file the run needs and does not have, before train() makes the run folder (a missing enemy
    checkpoint would otherwise leave an empty run folder behind)."""
    from policies.loader import SAFETY_SUFFIX
    from policies.train import STATE_FILE
    from swarm.errors import UserError

    if resume and not (out / STATE_FILE).is_file():
        raise UserError(f"--resume: {out / STATE_FILE}: no checkpoint to resume from (--out names the run folder)")
    named = [("evader", cfg.evader)] + [("more_evaders", spec) for spec in cfg.more_evaders]
    if cfg.init_actor not in ("", "imitation", "zero"):
        named.append(("init_actor", cfg.init_actor))
    for key, spec in named:
        path = Path(spec.removesuffix(SAFETY_SUFFIX))
        if spec not in ("td3", "scripted") and not path.is_file():
            raise UserError(f"{key} {spec}: no such checkpoint file {str(path)!r}")


def config_tables(path) -> set[str]:
    """The top-level tables of a --config TOML (empty if it cannot be read: TrainConfig.load reports why)."""
    import tomllib

    try:
        return set(tomllib.loads(Path(path).read_text()))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return set()


def is_scratch_config(path) -> bool:
    """Whether a --config is a from-scratch GM-TD3 config ([gm] / [fast] tables, `policies.gm_td3`) rather than a
    `policies.config.TrainConfig` one ([train], [td3], [evo], ...)."""
    return bool(config_tables(path) & {"gm", "fast"})


def is_ppo_config(path) -> bool:
    """Whether a --config is an IPPO baseline config (a [ppo] table, `policies.ppo`)."""
    return "ppo" in config_tables(path)


def _refuse_trainer_flags(args: argparse.Namespace, config: str, why: str) -> None:
    """UserError in one line when a config that carries its own budget is given the GA-TD3 trainer's flags."""
    from swarm.cli import UserError

    given = {"--algo": args.algo, "--episodes": args.episodes, "--evader": args.evader,
             "--population": args.population, "--grad-steps": args.grad_steps, "--resume": args.resume or None,
             "--ray": args.ray}
    refused = [flag for flag, value in given.items() if value is not None]
    if refused:
        raise UserError(f"--config {args.config}: {config} takes --seed, --out, --scenario, --threads and "
                        f"--no-progress, not {', '.join(refused)} ({why})")


def run_ppo(args: argparse.Namespace) -> int:
    """The IPPO baseline (`policies.ppo.train`) from a [ppo] config such as policies/pretrained/ippo.toml: same
    config, seed and CPU kind, same actor."""
    from sim.config import ConfigError
    from swarm.cli import UserError

    _refuse_trainer_flags(args, "an IPPO config ([ppo] table, policies/ppo.py)",
                          "its budget is in the file; the enemy is the scripted one")
    import dataclasses as dc

    from policies.ppo import PPOConfig, train
    from swarm.common import load_scenario

    try:
        cfg = PPOConfig.load(args.config)
        cfg = dc.replace(cfg, **{k: v for k, v in {"seed": args.seed, "torch_threads": args.threads}.items()
                                 if v is not None})
    except (ValueError, TypeError, ConfigError) as err:
        raise UserError(f"--config {args.config}: {err}") from None
    scenario = load_scenario(args.scenario) if args.scenario else None
    out = args.out or Path("runs") / f"ippo-s{cfg.seed}"
    print(f"swarm train: IPPO from a random start ({args.config}), seed {cfg.seed}, {cfg.n_worlds} worlds, "
          f"budget {cfg.env_steps} env steps ({cfg.rollout_steps} per iteration) -> {out}", flush=True)
    train(cfg, out, log=lambda line: print(f"  {line}", flush=True), scenario=scenario,
          config_path=str(args.config))
    print(f"{out}: pursuer policy {out / 'pursuer.pt'} (the Gaussian's mean, normaliser folded in), learner "
          f"{out / 'learner.pt'}")
    return 0


def run_scratch(args: argparse.Namespace) -> int:
    """GM-TD3 from a random start on the FastTD3 core (`policies.gm_td3.train`), from a [gm] / [fast] / [evo]
    config such as policies/pretrained/gm_td3_scratch.toml: same config, seed and CPU kind, same actor."""
    from sim.config import ConfigError
    from swarm.cli import UserError

    _refuse_trainer_flags(args, "a from-scratch GM-TD3 config ([gm] / [fast] tables, policies/gm_td3.py)",
                          "its budget and population are in the file")
    import dataclasses as dc

    from policies.gm_td3 import GMTD3Config, train
    from swarm.common import load_scenario

    try:
        cfg = GMTD3Config.load(args.config)
    except (ValueError, TypeError, ConfigError) as err:
        raise UserError(f"--config {args.config}: {err}") from None
    fast = {k: v for k, v in {"seed": args.seed, "torch_threads": args.threads}.items() if v is not None}
    if fast:
        cfg = dc.replace(cfg, fast=dc.replace(cfg.fast, **fast))
    scenario = load_scenario(args.scenario) if args.scenario else None
    out = args.out or Path("runs") / f"{cfg.algo}-scratch-s{cfg.fast.seed}"
    print(f"swarm train: {cfg.algo} from a random start ({args.config}), seed {cfg.fast.seed}, "
          f"{cfg.fast.n_worlds} worlds, population {cfg.population_size}, budget {cfg.env_steps} env steps "
          f"({cfg.generation_steps} per generation) -> {out}", flush=True)
    train(cfg, out, log=lambda line: print(f"  {line}", flush=True), scenario=scenario,
          config_path=str(args.config))
    print(f"{out}: pursuer policy {out / 'pursuer.pt'} (best on validation, normaliser folded in), learner "
          f"{out / 'learner.pt'}")
    return 0


def run(args: argparse.Namespace) -> int:
    from policies.checkpoint import CheckpointError
    from policies.train import train
    from sim.config import ConfigError
    from swarm.cli import UserError

    if args.config and is_ppo_config(args.config):
        return run_ppo(args)
    if args.config and is_scratch_config(args.config):
        return run_scratch(args)

    try:
        cfg = build_config(args)
    except ConfigError as err:
        raise UserError(str(err)) from None
    out = args.out or Path("runs") / f"{cfg.algo}-s{cfg.seed}"
    check_files(cfg, out, args.resume)
    pool = open_pool(args, cfg.torch_threads)
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=cfg.episodes, unit="ep", desc=f"train {cfg.algo}", dynamic_ncols=True)

    def progress(record: dict) -> None:
        if bar is None:
            return
        bar.n = min(record["episodes"], cfg.episodes)
        best = record.get("charts/fitness_best", record["charts/fitness_td3"])
        success = record.get("charts/success_best", record["charts/success_td3"])
        bar.set_postfix(gen=record["generation"], fitness=f"{best:.1f}", success=f"{100 * success:.0f}%",
                        td3=f"{100 * record['charts/success_td3']:.0f}%", refresh=False)
        bar.refresh()

    log = bar.write if bar is not None else print
    if pool is not None:  # worker replacements: on stderr, and counted in metrics.jsonl (workers/replaced)
        pool.log = lambda s: bar.write(s, file=sys.stderr) if bar is not None else print(s, file=sys.stderr)
    try:
        trainer = train(cfg, out, resume=args.resume, progress=progress, log=log, pool=pool)
    except CheckpointError as err:
        raise UserError(str(err)) from None
    finally:
        if bar is not None:
            bar.close()
        if pool is not None:
            pool.close()
    print(f"{out}: {trainer.generation} generations, {trainer.episodes_done} episodes, "
          f"{trainer.env_steps} env steps, {trainer.grad_steps} gradient steps; pursuer policy {out / 'pursuer.pt'}")
    return 0

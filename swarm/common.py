"""Arguments and helpers shared by several commands: the scenario, run folders, progress bars, logging."""

from __future__ import annotations

import argparse
import datetime
import warnings
from pathlib import Path

from sim.config import ConfigError, ScenarioConfig
from swarm import options
from swarm.errors import UserError

RUNS_DIR = Path("runs")


def add_scenario_args(parser: argparse.ArgumentParser) -> None:
    built_in = ScenarioConfig()
    g = parser.add_argument_group("scenario")
    g.add_argument("--scenario", metavar="FILE", type=options.existing_file,
                   help="scenario TOML (keys of sim.config.ScenarioConfig); the flags below override it")
    g.add_argument("--speed-ratio", type=options.scenario_field("speed_ratio"), metavar="R",
                   help=f"enemy max speed / pursuer max speed (default: the scenario's, {built_in.speed_ratio:g} "
                        f"built in)")
    g.add_argument("--nfz", type=options.scenario_field("n_nfz"), metavar="K",
                   help=f"number of no-fly zones (default: the scenario's, {built_in.n_nfz} built in)")
    g.add_argument("--n-pursuers", type=options.positive_int, metavar="N",
                   help=f"a fixed team of N pursuers in every episode: sets the scenario's n_pursuers_min and "
                        f"n_pursuers_max to N, at most its n_pursuers_max (default: the scenario's; built in, drawn "
                        f"from {built_in.n_pursuers_min}..{built_in.n_pursuers_max} per episode)")


def load_scenario(path: str | Path) -> ScenarioConfig:
    """`ScenarioConfig.load`, with a file that is not text reported as a user error as well."""
    try:
        return ScenarioConfig.load(path)
    except UnicodeDecodeError as err:
        raise UserError(f"{path}: not a TOML text file (byte {err.start} is not UTF-8)") from None


def one_torch_thread() -> None:
    """torch on one intra-op thread, for commands that fly a policy one tick at a time (a handful of rows per
    call): a second thread only adds a hand-off per product, and on a busy machine that hand-off waits. Measured
    on a loaded 2-core machine: the shipped actor on 7 rows took 94 ms a call with 2 threads, 1.5 ms with 1."""
    import torch

    torch.set_num_threads(1)


def load_policy_arg(spec: str, cfg: ScenarioConfig, side: str):
    """`policies.loader.load_policy` for a command-line SPEC: any problem with a named checkpoint file (missing,
    truncated, tampered, foreign, incompatible, contents that do not fit an actor) is a one-line UserError."""
    from policies.checkpoint import CheckpointError
    from policies.loader import SAFETY_SUFFIX, PolicySpecError, load_policy

    is_file = Path(spec.removesuffix(SAFETY_SUFFIX)).is_file()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")      # torch's unpickler warnings about a file that is refused anyway
        try:
            return load_policy(spec, cfg, side)
        except (PolicySpecError, CheckpointError) as err:
            raise UserError(_one_line(str(err))) from None
        except (KeyError, TypeError, ValueError, RuntimeError, AttributeError) as err:
            if not is_file:
                if isinstance(err, ValueError):
                    raise UserError(_one_line(str(err))) from None
                raise
            raise UserError(f"{spec}: not a usable {side} checkpoint (its contents do not fit an actor: "
                            f"{type(err).__name__} {_one_line(str(err))})") from None


def _one_line(text: str, limit: int = 300) -> str:
    """An error message on one line: torch's unpickler explains itself over many lines, with advice to load the
    file anyway, which is wrong for a file that failed its checks."""
    if "Weights only load failed" in text:
        head = text.split("(Weights only load failed", 1)[0].rstrip(" (")
        return f"{head} (not tensors and plain data that load safely; refused, nothing in it was run)"
    line = " ".join(text.split())
    return line if len(line) <= limit else line[:limit] + " ..."


def scenario_from_args(args: argparse.Namespace) -> ScenarioConfig:
    """The scenario of --scenario with --speed-ratio / --nfz applied, and --n-pursuers N as a fixed team:
    n_pursuers_min = n_pursuers_max = N in the scenario's own slots (ScenarioConfig.with_team_size), at most its
    n_pursuers_max."""
    cfg = load_scenario(args.scenario) if getattr(args, "scenario", None) else ScenarioConfig()
    flags = {"speed_ratio": ("--speed-ratio", getattr(args, "speed_ratio", None)),
             "n_nfz": ("--nfz", getattr(args, "nfz", None))}
    changes = {name: value for name, (_, value) in flags.items() if value is not None}
    if changes:
        try:
            cfg = cfg.replace(**changes)
        except ConfigError as err:    # e.g. a ratio that leaves the enemy's max speed under its min speed
            named = " ".join(f"{flag} {value}" for flag, value in flags.values() if value is not None)
            raise UserError(f"{named}: {err}") from None
    return with_team_size_arg(cfg, "--n-pursuers", getattr(args, "n_pursuers", None))


def with_team_size_arg(cfg: ScenarioConfig, option: str, n: int | None) -> ScenarioConfig:
    """`cfg` with the fixed team of `option` N (None: `cfg`), refused in one line above the scenario's slots."""
    if n is None:
        return cfg
    options.check_range(option, n, 1, cfg.n_pursuer_slots, "the scenario's n_pursuers_max"
                        if cfg.pursuer_slots is None else "the scenario's pursuer_slots")
    return cfg.with_team_size(n)


def sitl_origin(cfg: ScenarioConfig, default=None):
    """The SITL's geodetic origin (sim.sitl.geo.Origin): the layout's home when the scenario has one (so the
    vehicles report the lat/lon its geodetic positions were written in), else `default` (None: Origin())."""
    from sim.sitl.geo import Origin

    home = cfg.layout.home_deg if cfg.layout is not None else None
    if home is None:
        return default or Origin()
    return Origin(lat_deg=home[0], lon_deg=home[1])


def run_dir(command: str, out: str | None = None) -> Path:
    """`out` if given, else runs/<command>-<UTC time>; created."""
    if out:
        path = Path(out)
    else:
        stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%d-%H%M%S")
        path = RUNS_DIR / f"{command}-{stamp}"
        i = 1
        while path.exists():
            path = RUNS_DIR / f"{command}-{stamp}-{i}"
            i += 1
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UserError(f"run folder {path}: cannot create ({err.strerror or err})") from None
    return path


def add_log_args(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("logging")
    g.add_argument("--out", metavar="DIR", type=options.output_dir, help="run folder (default runs/<command>-<time>)")
    g.add_argument("--no-log", action="store_true", help="write no MCAP log")
    g.add_argument("--rrd", metavar="FILE", type=options.output_file, help="also save a Rerun recording to FILE")
    g.add_argument("--rerun", nargs="?", const="spawn", metavar="URL", type=options.rerun_target,
                   help="stream live to Rerun: spawn a viewer, or connect to a gRPC URL "
                        "(e.g. rerun+http://127.0.0.1:9876/proxy)")


def open_run_log(args: argparse.Namespace, command: str, cfg: ScenarioConfig, seed: int | None, policy: str,
                 checkpoint: str | None = None, folder: Path | None = None, default_rrd: bool = False):
    """The run's RunLog (or None with --no-log) and its folder. A Rerun sink is attached with --rrd/--rerun (or
    `default_rrd`, which saves run.rrd in the folder)."""
    folder = folder or run_dir(command, getattr(args, "out", None))
    if getattr(args, "no_log", False):
        return None, folder
    from logs.metadata import run_metadata
    from logs.runlog import RunLog

    sink = None
    rrd = getattr(args, "rrd", None) or (str(folder / "run.rrd") if default_rrd else None)
    live = getattr(args, "rerun", None)
    if rrd or live:
        from logs.rerun_sink import RerunSink
        sink = RerunSink.create(command, rrd_path=rrd, connect_url=None if live in (None, "spawn") else live,
                                spawn=live == "spawn", cfg=cfg)
    meta = run_metadata(command, cfg, seed=seed, policy=policy,
                        checkpoint_path=checkpoint if checkpoint and Path(checkpoint).exists() else None)
    return RunLog.open(folder / "run.mcap", meta, cfg=cfg, rerun_sink=sink), folder


def write_eval_run(args: argparse.Namespace, cfg: ScenarioConfig, report: dict, pursuer_spec: str, channel: str,
                   rows: list[dict]) -> Path:
    """An eval run folder: `report.json` (the report as printed with --json) and `run.mcap` with `rows` on the
    eval channel named `channel`; returns the folder."""
    import json

    from logs.metadata import run_metadata
    from logs.runlog import RunLog

    out = run_dir("eval", args.out)
    (out / "report.json").write_text(json.dumps(report, indent=2, default=float))
    meta = run_metadata("eval", cfg, seed=args.seed, policy=pursuer_spec,
                        checkpoint_path=pursuer_spec if Path(pursuer_spec).is_file() else None)
    with RunLog.open(out / "run.mcap", meta, cfg=cfg) as log:
        log.log_eval(channel, rows)
    return out

"""`swarm replay RUN.mcap`: rebuild a run's Rerun picture from its MCAP log (to an .rrd file or a viewer)."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from swarm import options


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "replay", help="replay a run log (MCAP) into Rerun: an .rrd file or a live viewer",
        description="Read RUN.mcap (also one cut short by a crash) and draw the same picture the live run drew. "
                    "Without --rrd or --rerun it writes RUN.rrd beside the log.")
    p.add_argument("run", type=options.existing_file, metavar="RUN.mcap", help="a run log written by any swarm command")
    p.add_argument("--rrd", type=options.output_file_path, metavar="OUT.rrd",
                   help="save the recording to this file (default: RUN.rrd beside the log, without --rerun)")
    p.add_argument("--rerun", nargs="?", const="spawn", metavar="URL", type=options.rerun_target,
                   help="stream to a viewer: a gRPC URL (rerun+http://HOST:PORT/proxy), or no value to spawn one")
    p.add_argument("--to-bridge", action="store_true",
                   help="fly the bridge again on the recorded telemetry frames (with the logged policy and scenario) and "
                        "compare its setpoints with the recorded ones byte for byte; exit 1 on a difference")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from logs.errors import LogError
    from logs.reader import open_run
    from swarm.cli import UserError

    try:
        log = open_run(args.run)
    except LogError as err:
        raise UserError(str(err)) from None
    if not log.metadata and log.n_messages == 0:
        raise UserError(f"{args.run}: no run-log record could be read (no run metadata, no messages): not a "
                        f"swarm run log, or one cut short before its first record"
                        + (f" ({log.cut_short_reason})" if log.cut_short else ""))
    print(log.describe())
    if args.to_bridge:
        from swarm.common import one_torch_thread

        one_torch_thread()
        return _to_bridge(log)
    return _to_rerun(log, args)


def _to_rerun(log, args: argparse.Namespace) -> int:
    from logs.errors import LogError
    from logs.replay import replay, scenario_of
    from logs.rerun_sink import RerunSink
    from swarm.cli import UserError

    rrd = args.rrd if args.rrd is not None or args.rerun else args.run.with_suffix(".rrd")
    url = None if args.rerun in (None, "spawn") else args.rerun
    try:
        cfg = scenario_of(log)
        sink = RerunSink.create(args.run.stem, rrd_path=rrd, connect_url=url, spawn=args.rerun == "spawn", cfg=cfg)
        summary = replay(log, sink)
        sink.close()
    except LogError as err:
        raise UserError(str(err)) from None
    events = ", ".join(f"{k} {v}" for k, v in sorted(summary.events.items())) or "none"
    print(f"replayed {summary.frames} world frames ({summary.episodes} episodes; events: {events}), "
          f"{summary.reward_steps} reward steps, {summary.generations} training generations")
    if rrd is not None:
        print(f"wrote {rrd}")
    if log.cut_short:
        print(f"note: {args.run} was cut short ({log.cut_short_reason}); the replay shows what it holds")
    return 0


def _to_bridge(log) -> int:
    from bridge.replay_check import ReplayError, check_setpoints, options_of, scenario_of
    from swarm.cli import UserError

    try:
        options_of(log)                      # a run the bridge flew, before loading anything
        cfg = scenario_of(log)
        policy, spec = policy_of(log, cfg)
        print(f"replaying the recorded telemetry into the bridge: pursuers={spec}")
        result = check_setpoints(log, policy, cfg)
    except ReplayError as err:
        raise UserError(str(err)) from None
    print(result)
    return 0 if result.ok else 1


def pursuer_spec(log) -> str:
    """The pursuers' policy SPEC a run flew: `pursuers=SPEC` in the run's `policy` metadata (demo, fly)."""
    text = log.metadata.get("policy", "")
    match = re.search(r"(?:^|\s)pursuers=(\S+)", text)
    return match.group(1) if match else text.strip()


def policy_of(log, cfg):
    """(the policy, its SPEC) as logged; a checkpoint must be the very file the run flew (same sha256)."""
    from logs.metadata import file_sha256
    from policies.loader import PRETRAINED
    from swarm.cli import UserError
    from swarm.commands.fly import load

    spec = pursuer_spec(log)
    if not spec:
        raise UserError(f"{log.path}: the run metadata names no policy to replay into the bridge")
    path = PRETRAINED["pursuers"] if spec == "pretrained" else Path(spec)
    if spec == "pretrained" or path.suffix == ".pt" or path.exists():
        logged = log.metadata.get("policy_checkpoint_sha256", "")
        if not path.is_file():
            raise UserError(f"{log.path}: the run flew the checkpoint {path}, which is not on disk here")
        if not logged:
            raise UserError(f"{log.path}: the run flew the checkpoint {path} but logged no sha256 of it, so the "
                            f"file on disk cannot be shown to be the one flown; refusing to compare")
        on_disk = file_sha256(path)
        if on_disk != logged:
            raise UserError(f"{path}: this checkpoint (sha256 {on_disk[:16]}...) is not the one the run flew (sha256 "
                            f"{logged[:16]}...); its setpoints would differ for that reason alone. Restore the "
                            f"checkpoint the run flew to compare the bridge")
    return load(spec, cfg, "pursuers"), spec

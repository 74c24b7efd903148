"""`swarm replay RUN.mcap`: rebuild a run's Rerun picture from its MCAP log (to an .rrd file or a viewer)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "replay", help="replay a run log (MCAP) into Rerun: an .rrd file or a live viewer",
        description="Read RUN.mcap (also one cut short by a crash) and draw the same picture the live run drew. "
                    "Without --rrd or --rerun it writes RUN.rrd beside the log.")
    p.add_argument("run", type=Path, metavar="RUN.mcap", help="a run log written by any swarm command")
    p.add_argument("--rrd", type=Path, metavar="OUT.rrd", help="save the recording to this file")
    p.add_argument("--rerun", nargs="?", const="spawn", metavar="URL",
                   help="stream to a viewer: a gRPC URL (rerun+http://HOST:PORT/proxy), or no value to spawn one")
    p.add_argument("--to-bridge", action="store_true",
                   help="feed the recorded MAVLink frames through the bridge and compare its setpoints byte for byte")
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
    from swarm.cli import UserError

    try:
        from bridge.replay_check import check_setpoints  # the bridge's own decoder + policy
    except ImportError:
        raise UserError("--to-bridge needs the bridge package (bridge.replay_check), which is not built yet; "
                        "the log's /mavlink/<sysid>/from_vehicle and /to_vehicle channels hold what it will compare")
    result = check_setpoints(log)
    print(result)
    return 0 if getattr(result, "ok", False) else 1

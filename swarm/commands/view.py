"""`swarm view RUN.mcap|RUN.rrd [--web]`: open Rerun's viewer on a run (a run log is replayed first)."""

from __future__ import annotations

import argparse
import subprocess
import tempfile
from pathlib import Path

from swarm import options


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "view", help="open Rerun's viewer on a run log (.mcap) or recording (.rrd)",
        description="Open the native Rerun viewer, or with --web serve Rerun's web viewer (for a headless machine: "
                    "forward the port, e.g. ssh -L 9090:127.0.0.1:9090). A .mcap run log is replayed to a "
                    "temporary .rrd first, so it shows the run's own picture.")
    p.add_argument("path", type=options.existing_file, metavar="RUN.mcap|RUN.rrd")
    p.add_argument("--web", action="store_true", help="serve the web viewer instead of opening a window")
    p.add_argument("--bind", default="127.0.0.1", metavar="ADDRESS", type=options.ip_address,
                   help="address the web viewer and its gRPC server listen on (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=options.port, default=9090, metavar="PORT", help="web viewer HTTP port")
    p.add_argument("--grpc-port", type=options.port, default=9876, metavar="PORT",
                   help="gRPC port the web viewer streams from")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from swarm.cli import UserError

    path: Path = args.path
    if args.web:   # the viewer binds them after start-up and fails with its own report; refuse a port in use now
        if args.port == args.grpc_port:
            raise UserError(f"--port {args.port} --grpc-port {args.grpc_port}: must be two different ports")
        options.check_free_port(f"--port {args.port}", args.bind, args.port)
        options.check_free_port(f"--grpc-port {args.grpc_port}", args.bind, args.grpc_port)
    from logs.rerun_tools import viewer_binary

    with tempfile.TemporaryDirectory(prefix="swarm-view-") as tmp:
        rrd = path if path.suffix == ".rrd" else _replay_to_rrd(path, Path(tmp) / f"{path.stem}.rrd")
        cmd = [str(viewer_binary()), str(rrd)]
        if args.web:
            cmd += ["--web-viewer", "--bind", args.bind, "--web-viewer-port", str(args.port),
                    "--port", str(args.grpc_port)]
            print(f"serving the web viewer at http://{args.bind}:{args.port} (Ctrl-C to stop)", flush=True)
        proc = subprocess.Popen(cmd)
        try:
            return proc.wait()
        except KeyboardInterrupt:
            proc.terminate()
            proc.wait(timeout=10)
            return 130


def _replay_to_rrd(path: Path, rrd: Path) -> Path:
    from logs.errors import LogError
    from logs.reader import open_run
    from logs.replay import replay, scenario_of
    from logs.rerun_sink import RerunSink
    from swarm.cli import UserError

    try:
        log = open_run(path)
        if log.cut_short:
            print(f"note: {path} was cut short ({log.cut_short_reason}); showing what it holds")
        sink = RerunSink.create(path.stem, rrd_path=rrd, cfg=scenario_of(log))
        replay(log, sink)
        sink.close()
    except LogError as err:
        raise UserError(str(err)) from None
    return rrd

"""The `swarm` command line: `swarm --help` lists the subcommands; each has its own `--help`."""

from __future__ import annotations

import argparse
import importlib
import sys

from sim.config import ConfigError
from swarm import __version__
from swarm.commands import COMMAND_MODULES
from swarm.errors import UserError
from swarm.options import SwarmParser


def build_parser() -> argparse.ArgumentParser:
    """The whole command line. Command modules import what they run inside their functions, so building this (and
    `swarm --help`) imports no torch, Ray, Rerun, pymavlink or matplotlib."""
    parser = SwarmParser(
        prog="swarm",
        description="MAVLink-compatible control stack for UAV swarm pursuit: simulate, train, fly, log, replay.",
    )
    parser.add_argument("--version", action="version", version=f"swarm {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"swarm.commands.{name}")
        except ModuleNotFoundError as err:
            if err.name != f"swarm.commands.{name}":
                raise
            continue  # command not built yet
        module.register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        # parse_args would report an unknown argument with the top-level usage; the command's own is the useful one
        args, unknown = parser.parse_known_args(argv)
        if unknown:
            getattr(args, "command_parser", parser).error(f"unrecognized arguments: {' '.join(unknown)}")
    except SystemExit as done:   # --help / --version (0), or a refused value (2: argparse printed usage + error)
        return done.code if isinstance(done.code, int) else 0
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    name = args.command_parser.prog      # "swarm eval", "swarm faults loss": as argparse names it in its errors
    try:
        return int(args.func(args) or 0)
    except (UserError, ConfigError) as err:
        print(f"{name}: error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

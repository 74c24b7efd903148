"""The `swarm` command line: `swarm --help` lists the subcommands; each has its own `--help`."""

from __future__ import annotations

import argparse
import importlib
import sys

from sim.config import ConfigError
from swarm import __version__
from swarm.commands import COMMAND_MODULES
from swarm.errors import UserError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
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
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (UserError, ConfigError) as err:
        print(f"swarm {args.command}: error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print(f"swarm {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

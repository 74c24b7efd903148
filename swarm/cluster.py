"""The `--ray [auto|ADDRESS]` and `--workers N` flags of `swarm train` and `swarm eval`, and the pool they open."""

from __future__ import annotations

import argparse
import sys
from typing import Callable

from swarm import options
from swarm.errors import UserError

LOCAL = "local"


def add_ray_args(parser: argparse.ArgumentParser, what: str) -> None:
    g = parser.add_argument_group("scaling out (optional extra: pip install \".[ray]\")")
    g.add_argument("--ray", nargs="?", const=LOCAL, default=None, metavar="auto|ADDRESS",
                   help=f"fly {what} on Ray workers (actors): no value starts a local Ray cluster on this machine; "
                        "'auto' joins the cluster `ray start` runs here; ADDRESS (host:port) joins that cluster's "
                        "head. Same seed, same result as without --ray")
    g.add_argument("--workers", type=options.positive_int, metavar="N",
                   help="Ray workers, one CPU each (default: every CPU of the cluster; needs --ray)")


def open_pool(args: argparse.Namespace, torch_threads: int = 1, log: Callable[[str], None] | None = None):
    """The RayPool the flags ask for, or None without --ray."""
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers {args.workers}: must be at least 1")
    if args.ray is None:
        if args.workers is not None:
            raise UserError("--workers needs --ray")
        return None
    from policies.distributed import RayMissing, RayPool

    address = None if args.ray == LOCAL else args.ray
    log = log or (lambda s: print(s, file=sys.stderr))
    try:
        pool = RayPool.start(address, args.workers, log, torch_threads)
    except RayMissing as err:
        raise UserError(str(err)) from None
    except ValueError as err:
        raise UserError(f"--workers: {err}") from None
    except ConnectionError as err:
        raise UserError(f"--ray {args.ray}: cannot reach the Ray cluster ({_first_line(err)})") from None
    log(f"ray: {pool.n_workers} workers on {'a local cluster' if address is None else address}")
    return pool


def _first_line(err: Exception) -> str:
    return (str(err).strip().splitlines() or [type(err).__name__])[0]

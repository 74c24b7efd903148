"""Checking the command line's values before a command does anything.

Argparse `type=` functions here refuse a malformed value at parse time (argparse then prints the command's usage and
one `error:` line naming the option, the value and what is allowed, and exits 2). Checks that need more than one
value or the scenario (`check_range`, `check_free_port`) raise UserError, which `swarm.cli` prints as one line with
exit code 2. Commands run both before they create a run folder, open a log or a socket.

`SwarmParser` is the parser class of every command: an unknown argument is reported with the usage of the command it
was given to, and `--help` shows each option's default once.

Light on purpose: building the parser imports this, and `swarm --help` should not wait for numpy or torch.
"""

from __future__ import annotations

import argparse
import ipaddress
import math
import socket
from pathlib import Path
from typing import Callable

from swarm.errors import UserError

SEED_MAX = 2**63 - 1        # seeds end up in int64 arrays and torch generators
PORT_MAX = 65535


# -- argparse type functions -----------------------------------------------------------------------------------
def _int_text(n: int) -> str:
    """2^63-1 for 9223372036854775807: a bound a reader recognises."""
    return f"2^{(n + 1).bit_length() - 1}-1" if n >= 2**32 and (n + 1) & n == 0 else str(n)


def _bounds(lo, hi, lo_open: bool = False, integer: bool = True) -> str:
    if integer:
        lo, hi = (None if v is None else _int_text(v) for v in (lo, hi))
        if lo is not None and hi is not None:
            return f"an integer in {lo}..{hi}"
        return f"an integer >= {lo}" if lo is not None else f"an integer <= {hi}" if hi is not None else "an integer"
    if lo is not None and hi is not None:
        return f"a number in {'(' if lo_open else '['}{lo:g}, {hi:g}]"
    if lo is not None:
        return f"a finite number {'>' if lo_open else '>='} {lo:g}"
    return f"a finite number <= {hi:g}" if hi is not None else "a finite number"


def integer(lo: int | None = None, hi: int | None = None, why: str = "") -> Callable[[str], int]:
    """A type: a whole number in lo..hi (either end may be open)."""
    allowed = _bounds(lo, hi) + (f" ({why})" if why else "")

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {allowed}, not {text!r}") from None
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"must be {allowed}, not {text}")
        return value

    parse.__name__ = "integer"
    return parse


def number(lo: float | None = None, hi: float | None = None, lo_open: bool = False,
           why: str = "") -> Callable[[str], float]:
    """A type: a finite number in [lo, hi] (or (lo, hi] with lo_open); NaN and infinities are refused."""
    allowed = _bounds(lo, hi, lo_open, integer=False) + (f" ({why})" if why else "")

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {allowed}, not {text!r}") from None
        if (not math.isfinite(value) or (lo is not None and (value <= lo if lo_open else value < lo))
                or (hi is not None and value > hi)):
            raise argparse.ArgumentTypeError(f"must be {allowed}, not {text}")
        return value

    parse.__name__ = "number"
    return parse


# Upper ends keep a value where the code can take it: a timeout past ~1e9 s overflows the C timeval of a
# socket or sleep, an episode count past ~1e8 would not fit the per-episode result arrays in memory, a rate past
# 1 kHz is a busy loop.
SECONDS_MAX = 1e6           # 11.6 days
EPISODES_MAX = 10_000_000
BATCH_MAX = 100_000         # worlds flown at once (memory)
RATE_MAX_HZ = 1000.0
SPEEDUP_MAX = 10_000.0

positive_int = integer(1)
non_negative_int = integer(0)
seed = integer(0, SEED_MAX)
episodes = integer(1, EPISODES_MAX)
batch = integer(1, BATCH_MAX)
port = integer(1, PORT_MAX)
port_or_zero = integer(0, PORT_MAX, "0: a free port")
positive_seconds = number(0, SECONDS_MAX, lo_open=True)
non_negative_seconds = number(0, SECONDS_MAX)
rate_hz = number(0, RATE_MAX_HZ, lo_open=True)
speedup = number(0, SPEEDUP_MAX, lo_open=True)
fraction = number(0, 1)


def scenario_range(name: str) -> tuple[float, float]:
    """(lo, hi) of a scenario field, as sim.config validates it."""
    import dataclasses

    from sim.config import ScenarioConfig

    f = next(f for f in dataclasses.fields(ScenarioConfig) if f.name == name)
    return f.metadata["lo"], f.metadata["hi"]


def scenario_field(name: str) -> Callable[[str], float | int]:
    """A type for a flag that sets one scenario field: the field's own range from sim.config (so the refusal comes
    at parse time, before anything runs)."""
    import dataclasses

    from sim.config import ScenarioConfig

    lo, hi = scenario_range(name)
    is_int = next(f for f in dataclasses.fields(ScenarioConfig) if f.name == name).type in ("int", int)
    why = f"scenario {name}"
    return integer(int(lo), int(hi), why) if is_int else number(lo, hi, why=why)


def existing_file(text: str) -> Path:
    """A type: a file that exists and is not a folder (`cannot read` in the message, as sim.config says it)."""
    path = Path(text)
    if not path.exists():
        raise argparse.ArgumentTypeError(f"{text}: cannot read (no such file)")
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"{text}: cannot read (not a file)")
    return path


def output_file(text: str) -> str:
    """A type: a file to write (its missing folders are made); refused now, not at the end of a run, when it names
    a folder or a file stands where one of its folders would go."""
    path = Path(text)
    if not text or path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r}: is a folder, expected a file name")
    _no_file_in_the_way(text, path.parent)
    return text


def output_file_path(text: str) -> Path:
    """`output_file`, as a Path."""
    return Path(output_file(text))


def output_dir(text: str) -> str:
    """A type: a folder to create (or reuse); refused when a file stands where it or one of its parents would go."""
    if not text:
        raise argparse.ArgumentTypeError("an empty folder name")
    _no_file_in_the_way(text, Path(text))
    return text


def output_dir_path(text: str) -> Path:
    """`output_dir`, as a Path."""
    return Path(output_dir(text))


def _no_file_in_the_way(text: str, folder: Path) -> None:
    for p in (folder, *folder.parents):
        if p.exists() and not p.is_dir():
            raise argparse.ArgumentTypeError(f"{text}: {p} is a file, not a folder")


def ip_address(text: str) -> str:
    """A type: a numeric IPv4 or IPv6 address (a bind address, not a host name)."""
    try:
        ipaddress.ip_address(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an IP address (e.g. 127.0.0.1)") from None
    return text


def rerun_url(text: str) -> str:
    """A type: a Rerun gRPC URL (rerun+http://HOST:PORT/proxy); a typo would otherwise fail in the log's writer
    process after the run has started."""
    scheme, sep, rest = text.partition("://")
    if not sep or scheme not in ("rerun", "rerun+http", "rerun+https") or not rest:
        raise argparse.ArgumentTypeError(f"{text!r} is not a Rerun URL (e.g. rerun+http://127.0.0.1:9876/proxy)")
    return text


def mavlink_url(text: str) -> str:
    """A type: a pymavlink connection string the bridge can open: tcp:HOST:PORT, tcpin:, udpin:, udp:, udpout:,
    udpbcast: HOST:PORT, or a serial DEVICE[,BAUD] that exists."""
    scheme, sep, rest = text.partition(":")
    if sep and scheme in NETWORK_SCHEMES:
        host, _, port_text = rest.rpartition(":")
        if not host or not port_text.isdigit() or not 1 <= int(port_text) <= PORT_MAX:
            raise argparse.ArgumentTypeError(f"{text!r}: expected {scheme}:HOST:PORT with PORT in 1..{PORT_MAX}")
        return text
    device, _, baud = text.partition(",")
    if baud and not (baud.isdigit() and int(baud) > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: expected DEVICE,BAUD with BAUD a positive integer")
    if not Path(device).exists():
        raise argparse.ArgumentTypeError(f"{text!r}: neither a network connection ({', '.join(NETWORK_SCHEMES)}"
                                         f":HOST:PORT) nor an existing serial device")
    return text


NETWORK_SCHEMES = ("tcp", "tcpin", "udp", "udpin", "udpout", "udpbcast")
LISTENING_SCHEMES = {"tcpin": socket.SOCK_STREAM, "udp": socket.SOCK_DGRAM, "udpin": socket.SOCK_DGRAM}


def check_url_ports_free(option: str, urls: list[str]) -> None:
    """UserError when a connection string that listens (tcpin:, udp:, udpin:) names a port already in use."""
    for url in urls:
        scheme, _, rest = url.partition(":")
        if scheme in LISTENING_SCHEMES:
            host, _, port_text = rest.rpartition(":")
            check_free_port(f"{option} {url}", host, int(port_text), LISTENING_SCHEMES[scheme])


def rerun_target(text: str) -> str:
    """A type for --rerun [URL]: a Rerun URL, or `spawn` (what the bare flag means: spawn a viewer)."""
    return text if text == "spawn" else rerun_url(text)


# -- checks that need the scenario or several values (UserError: one line, exit 2) -----------------------------
def check_range(option: str, value: int | float | None, lo: float, hi: float, why: str = "") -> None:
    """UserError `--option value: must be an integer in lo..hi (why)` unless lo <= value <= hi (None passes)."""
    if value is None or lo <= value <= hi:
        return
    kind = f"an integer in {lo}..{hi}" if isinstance(value, int) else f"a number in [{lo:g}, {hi:g}]"
    raise UserError(f"{option} {value}: must be {kind}" + (f" ({why})" if why else ""))


def check_free_port(what: str, host: str, port_number: int, kind: int = socket.SOCK_STREAM) -> None:
    """UserError `WHAT: cannot listen on HOST:PORT (...)` unless the port can be bound now: for a port a program
    binds after the run has begun (Rerun's viewer, pymavlink's udpin:), a clean refusal before anything starts."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, kind) as sock:
        if kind == socket.SOCK_STREAM:   # as servers do: a port in TIME_WAIT is free, one with a listener is not
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host, port_number))
        except OSError as err:
            raise UserError(f"{what}: cannot listen on {host}:{port_number} ({err.strerror or err}; another "
                            f"program uses it? choose another port)") from None


# -- the parser class ------------------------------------------------------------------------------------------
class DefaultsOnceFormatter(argparse.HelpFormatter):
    """Appends `(default X)` to an option's help unless the help already says its default or there is none to say
    (None, a flag's False): argparse's ArgumentDefaultsHelpFormatter adds `(default: None)` beside hand-written
    defaults."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if ("default" in text.lower() or not action.option_strings or action.nargs == 0
                or default is None or default is argparse.SUPPRESS or default is False):
            return text
        return f"{text} (default %(default)s)"


class RawDescriptionDefaultsOnceFormatter(argparse.RawDescriptionHelpFormatter, DefaultsOnceFormatter):
    """DefaultsOnceFormatter keeping the description's own line breaks (a docstring with examples)."""


class SwarmParser(argparse.ArgumentParser):
    """The parser of `swarm` and each of its commands: each default once in --help, and every parser names itself in
    the parsed namespace (`command_parser`: the innermost wins), so `swarm.cli` reports an unknown argument with
    the usage of the command it was given to."""

    def __init__(self, *args, formatter_class=DefaultsOnceFormatter, **kwargs):
        super().__init__(*args, formatter_class=formatter_class, **kwargs)
        self.set_defaults(command_parser=self)


def lat_lon(text: str) -> tuple[float, float]:
    """A type: LAT,LON in degrees (LAT in [-90, 90], LON in [-180, 180])."""
    try:
        parts = tuple(float(x) for x in text.split(","))
    except ValueError:
        parts = ()
    if len(parts) != 2 or not all(math.isfinite(x) for x in parts) or not (-90 <= parts[0] <= 90
                                                                           and -180 <= parts[1] <= 180):
        raise argparse.ArgumentTypeError(f"{text!r}: expected LAT,LON with LAT in [-90, 90] and LON in [-180, 180] "
                                         f"degrees")
    return parts

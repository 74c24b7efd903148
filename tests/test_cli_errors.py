"""Bad input at the command line: every command refuses it before it creates a run folder, opens a log or a socket.

A refusal exits 2 with no traceback and leaves nothing behind in the working folder. Two kinds:
- argparse refuses a malformed value at parse time (`swarm.options` types): stderr is the command's own usage lines
  and then exactly one `swarm CMD: error: argument --opt: ...` line;
- a check that needs the scenario or several values (`UserError`, `ConfigError`): exactly one stderr line,
  `swarm CMD: error: --opt VALUE: ...`.
Each case names the option the error line must name. No case flies an episode: every check fails early.
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from swarm.cli import main
from swarm.commands import COMMAND_MODULES

PARSE, CHECK = "parse", "check"
SWARM = str(Path(sys.executable).parent / "swarm")

# (argv, the option the error line names, kind); grouped by the class of mistake
CASES = {
    "negative": [
        (["sitl", "--n-pursuers", "-1"], "--n-pursuers", PARSE),
        (["eval", "--seed", "-1"], "--seed", PARSE),
        (["demo", "--seed", "-7"], "--seed", PARSE),
        (["fly", "--sitl", "3", "--connect-timeout", "-5"], "--connect-timeout", PARSE),
        (["faults", "loss", "--delay", "-0.1"], "--delay", PARSE),
        (["sitl", "--enemy-delay", "-1"], "--enemy-delay", PARSE),
        (["experiment", "paper", "--seeds", "0", "-1"], "--seeds", PARSE),
    ],
    "zero": [
        (["sitl", "--n-pursuers", "0"], "--n-pursuers", PARSE),
        (["eval", "--episodes", "0"], "--episodes", PARSE),
        (["eval", "--batch", "0"], "--batch", PARSE),
        (["train", "--episodes", "0"], "--episodes", PARSE),
        (["train", "--workers", "0", "--ray"], "--workers", PARSE),
        (["sitl", "--speedup", "0"], "--speedup", PARSE),
        (["fly", "--sitl", "0"], "--sitl", PARSE),
        (["faults", "soak", "--rate", "0"], "--rate", PARSE),
        (["fuzz", "bridge", "--rate", "0"], "--rate", PARSE),
        (["fuzz", "sitl", "--frames", "0", "--seconds", "0"], "--frames 0 --seconds 0", CHECK),
    ],
    "nan": [
        (["sitl", "--speed-ratio", "nan"], "--speed-ratio", PARSE),
        (["fly", "--sitl", "3", "--alt", "nan"], "--alt", PARSE),
        (["faults", "loss", "--rates", "0,nan"], "--rates", PARSE),
        (["sitl", "--home", "nan,0"], "--home", PARSE),
        (["fly", "--sitl", "3", "--rate", "NaN"], "--rate", PARSE),
    ],
    "inf": [
        (["sitl", "--lockstep-timeout", "inf"], "--lockstep-timeout", PARSE),
        (["eval", "--speed-ratio", "inf"], "--speed-ratio", PARSE),
        (["fuzz", "sitl", "--seconds", "inf"], "--seconds", PARSE),
        (["faults", "soak", "--seconds", "-inf"], "--seconds", PARSE),
    ],
    "huge": [
        (["eval", "--n-pursuers", "7"], "--n-pursuers 7", CHECK),          # above the scenario's n_pursuers_max
        (["demo", "--n-pursuers", "9"], "--n-pursuers 9", CHECK),
        (["fly", "--sitl", "7"], "--sitl 7", CHECK),
        (["faults", "loss", "--n-pursuers", "7"], "--n-pursuers 7", CHECK),
        (["fuzz", "bridge", "--n-pursuers", "7"], "--n-pursuers 7", CHECK),
        (["sitl", "--n-pursuers", "17"], "--n-pursuers", PARSE),           # above the world's slot limit
        (["sitl", "--base-port", "65536"], "--base-port", PARSE),
        (["sitl", "--base-port", "65530"], "--base-port 65530", CHECK),    # vehicle 2 would be past 65535
        (["view", "x.rrd", "--port", "70000"], "--port", PARSE),
        (["eval", "--batch", "1000000000"], "--batch", PARSE),
        (["eval", "--seed", str(2**63)], "--seed", PARSE),
        (["fly", "--sitl", "3", "--connect-timeout", "1e300"], "--connect-timeout", PARSE),
        (["train", "--threads", "100000"], "--threads", PARSE),
        (["demo", "--nfz", "33"], "--nfz", PARSE),
        (["sitl", "--speed-ratio", "1e400"], "--speed-ratio", PARSE),
        (["faults", "soak", "--vehicles", "1000"], "--vehicles", PARSE),
        (["sitl", "--speed-ratio", "0.1"], "--speed-ratio 0.1", CHECK),    # in range, but under the enemy's min speed
        (["scenario", "import", "x.rrd", "--out", "s.toml", "--pa-lat", "91", "--pa-lon", "0"], "--pa-lat", PARSE),
        (["scenario", "import", "x.rrd", "--out", "s.toml", "--pa-lat", "-35"], "--pa-lat", CHECK),  # no --pa-lon
    ],
    "wrong type": [
        (["eval", "--episodes", "ten"], "--episodes", PARSE),
        (["sitl", "--nfz", "2.5"], "--nfz", PARSE),
        (["sitl", "--bind", "localhost:x"], "--bind", PARSE),
        (["view", "x.rrd", "--bind", "example.org"], "--bind", PARSE),
        (["demo", "--mode", "fast"], "--mode", PARSE),
        (["fly", "--connect", "udpin:127.0.0.1:x"], "--connect", PARSE),
        (["fly", "--connect", "tcp:127.0.0.1:0"], "--connect", PARSE),
        (["experiment", "paper", "--algos", "ppo"], "--algos", PARSE),
        (["bench", "gpu"], "target", PARSE),
        (["demo", "--rerun", "http://127.0.0.1:9876"], "--rerun", PARSE),
        (["faults", "loss", "--rates", "low"], "--rates", PARSE),
        (["train", "--population", "many"], "--population", PARSE),
    ],
    "missing file": [
        (["eval", "--scenario", "missing.toml"], "--scenario", PARSE),
        (["sitl", "--scenario", "missing.toml"], "--scenario", PARSE),
        (["replay", "missing.mcap"], "RUN.mcap", PARSE),
        (["view", "missing.rrd"], "RUN.mcap|RUN.rrd", PARSE),
        (["train", "--config", "missing.toml"], "--config", PARSE),
        (["experiment", "paper", "--config", "missing.toml"], "--config", PARSE),
        (["fly", "--connect", "/dev/no-such-serial-port"], "--connect", PARSE),
        (["train", "--evader", "missing.pt"], "evader missing.pt", CHECK),
        (["train", "--resume", "--out", "old-run"], "--resume", CHECK),
        (["experiment", "paper", "--eval-evaders", "missing.pt"], "missing.pt", CHECK),
        (["experiment", "ablation", "--baselines", "missing.pt"], "missing.pt", CHECK),
        (["eval", "--pursuers", "missing.pt"], "missing.pt", CHECK),
        (["key", "show", "missing.key"], "missing.key", CHECK),
        (["sitl", "--signing-key", "missing.key"], "missing.key", CHECK),
        (["demo", "--out", "a-file/run"], "--out", PARSE),               # a file where the folder would go
        (["faults", "loss", "--json", "a-file/report.json"], "--json", PARSE),
        (["scenario", "show", "missing.toml"], "FILE.toml", PARSE),
        (["scenario", "import", "missing.plan", "--out", "s.toml"], "FILE.plan", PARSE),
        (["scenario", "import", "x.rrd", "--out", "s.toml", "--pa-home"], "x.rrd", CHECK),   # not a plan (JSON)
        (["scenario", "export", "missing.toml", "--plan", "s.plan"], "FILE.toml", PARSE),
    ],
    "another experiment's flag": [
        (["experiment", "ablation", "--algos", "td3"], "--algos", CHECK),
        (["experiment", "paper", "--minutes", "5"], "--minutes", CHECK),
        (["experiment", "ablation", "--minutes", "0"], "--minutes", PARSE),
        (["experiment", "ablation", "--arms", "ppo"], "--arms", PARSE),
    ],
    "unknown argument": [
        (["eval", "--bogus"], "--bogus", PARSE),
        (["key", "new", "--bogus", "k"], "--bogus", PARSE),
        (["faults", "soak", "--bogus"], "--bogus", PARSE),
    ],
}


def _prog(argv: list[str]) -> str:
    """`swarm CMD [SUB]`: the parser that must report the error (its usage, its name on the error line)."""
    nested = {"key", "fuzz", "faults", "scenario"}
    return "swarm " + " ".join(argv[:2] if argv[0] in nested else argv[:1])


def assert_refused(rc: int, err: str, argv: list[str], option: str, kind: str) -> None:
    assert rc == 2, (argv, rc, err)
    assert "Traceback" not in err, err
    lines = err.rstrip("\n").splitlines()
    errors = [line for line in lines if ": error: " in line]
    assert len(errors) == 1, err
    assert lines[-1] == errors[0] and errors[0].startswith(f"{_prog(argv)}: error: "), err
    assert option in errors[0], (option, err)
    if kind == CHECK:
        assert len(lines) == 1, err                                   # one line, nothing else
    else:
        assert lines[0].startswith(f"usage: {_prog(argv)} "), err    # the command's own usage, then the error


def _every_case() -> list:
    return [pytest.param(argv, option, kind, id=f"{group}: {' '.join(argv)}")
            for group, cases in CASES.items() for argv, option, kind in cases]


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """An empty working folder holding only `a-file` (a file where some cases name a folder) and `x.rrd`."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a-file").write_text("not a folder\n")
    (tmp_path / "x.rrd").write_bytes(b"")
    return tmp_path


def _left_behind(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.name not in ("a-file", "x.rrd"))


@pytest.mark.parametrize("argv, option, kind", _every_case())
def test_bad_input_is_refused_in_one_line_and_leaves_nothing(workdir, capsys, argv, option, kind):
    rc = main(argv)
    out, err = capsys.readouterr()
    assert_refused(rc, err, argv, option, kind)
    assert _left_behind(workdir) == [], "a refusal must not create runs/ or anything else"


def test_every_command_has_cases():
    assert {argv[0] for cases in CASES.values() for argv, _, _ in cases} == set(COMMAND_MODULES)


@pytest.fixture
def busy_port():
    """A TCP port something listens on, on 127.0.0.1."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen(1)
        yield sock.getsockname()[1]


@pytest.fixture
def busy_udp_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        yield sock.getsockname()[1]


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_a_port_in_use_is_refused_cleanly(workdir, capsys, busy_port, busy_udp_port):
    free = str(_free_port())
    for argv, option in [
        (["sitl", "--base-port", str(busy_port)], f"--base-port {busy_port}"),
        (["view", "x.rrd", "--web", "--port", str(busy_port)], f"--port {busy_port}"),
        (["view", "x.rrd", "--web", "--port", free, "--grpc-port", str(busy_port)], f"--grpc-port {busy_port}"),
        (["fly", "--connect", f"tcpin:127.0.0.1:{busy_port}"], f"tcpin:127.0.0.1:{busy_port}"),
        (["fly", "--connect", f"udpin:127.0.0.1:{busy_udp_port}"], f"udpin:127.0.0.1:{busy_udp_port}"),
    ]:
        rc = main(argv)
        assert_refused(rc, capsys.readouterr().err, argv, option, CHECK)
        assert _left_behind(workdir) == [], argv


def test_the_installed_entry_point_refuses_cleanly(tmp_path, busy_port):
    """The real `swarm` script in a fresh process: a value argparse refuses, and a port in use (which used to leave
    a cut-short runs/sitl-*/run.mcap behind)."""
    for argv, option, kind in [(["sitl", "--n-pursuers", "0"], "--n-pursuers", PARSE),
                               (["sitl", "--base-port", str(busy_port)], f"--base-port {busy_port}", CHECK)]:
        proc = subprocess.run([SWARM, *argv], cwd=tmp_path, capture_output=True, text=True, timeout=60)
        assert_refused(proc.returncode, proc.stderr, argv, option, kind)
        assert proc.stdout == ""
        assert list(tmp_path.iterdir()) == [], argv


# -- the front door: building the parser is light, and --help shows each default once -------------------------
HEAVY = ("torch", "ray", "matplotlib", "rerun", "pymavlink", "mcap")


def test_building_the_parser_imports_no_heavy_module():
    code = ("import sys; from swarm.cli import build_parser; build_parser(); "
            f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert proc.stdout.strip() == "[]", proc.stdout


def _parsers(parser):
    """Every parser of the command tree (argparse keeps subparsers in a private action)."""
    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in dict.fromkeys(action.choices.values()):    # aliases map to the same parser
                yield from _parsers(sub)


def _help_texts(parser):
    """(option, its help as --help prints it) for each option of `parser`."""
    formatter = parser._get_formatter()
    for action in parser._actions:
        if action.help and action.option_strings:
            yield action, " ".join(formatter._expand_help(action).split())


def test_help_shows_each_default_once():
    from swarm.cli import build_parser

    for parser in _parsers(build_parser()):
        for action, text in _help_texts(parser):
            where = f"{parser.prog} {action.option_strings[0]}: {text}"
            assert text.lower().count("default") <= 1, where
            assert "(default None)" not in text and "default: None" not in text and "default False" not in text, where
            has_default = action.default is not None and action.default is not False and action.nargs != 0
            if has_default and action.default != argparse.SUPPRESS:
                assert "default" in text, where


def _help_of(command: str, option: str) -> str:
    from swarm.cli import build_parser

    parser = next(p for p in _parsers(build_parser()) if p.prog == f"swarm {command}")
    return next(text for action, text in _help_texts(parser) if option in action.option_strings)


def test_hand_written_defaults_are_the_configs():
    """train's and experiment's defaults live in TrainConfig / ExperimentConfig (which import torch), so their help
    spells them out; here they are checked against the configs."""
    from policies.config import ALGOS, TrainConfig
    from policies.experiment import ExperimentConfig
    from swarm.commands.train import ALGOS as CLI_ALGOS

    assert CLI_ALGOS == ALGOS
    from policies.ablation import ARMS, AblationConfig
    from swarm.commands.experiment import ARMS as CLI_ARMS
    assert CLI_ARMS == tuple(ARMS)
    from policies.ablation import DEFAULT_ARMS
    from swarm.commands.experiment import DEFAULT_ARMS as CLI_DEFAULT_ARMS
    assert CLI_DEFAULT_ARMS == DEFAULT_ARMS == AblationConfig().arms
    a, ar = AblationConfig(), AblationConfig.reduced()
    assert f"(default {a.minutes:g}; --reduced {ar.minutes:g})" in _help_of("experiment", "--minutes")
    assert f"ablation: {' '.join(f'{v:g}' for v in a.speed_ratios)}, --reduced " \
           f"{' '.join(f'{v:g}' for v in ar.speed_ratios)}" in _help_of("experiment", "--ratios")
    assert f"{a.eval_episodes}, --reduced {ar.eval_episodes}" in _help_of("experiment", "--eval-episodes")
    assert f"(default {' '.join(a.baselines)}:" in _help_of("experiment", "--baselines")
    t = TrainConfig()
    for option, value in [("--algo", t.algo), ("--episodes", t.episodes), ("--seed", t.seed),
                          ("--threads", t.torch_threads), ("--grad-steps", t.grad_steps_per_generation),
                          ("--population", t.evo.population_size), ("--evader", t.evader)]:
        assert f"(default {value}" in _help_of("train", option) or f"; default {value})" in _help_of("train", option)
    full, reduced = ExperimentConfig(), ExperimentConfig.reduced()

    def spelled(values) -> str:
        return " ".join(f"{v:g}" for v in values)

    for option, a, b in [("--seeds", spelled(full.seeds), spelled(reduced.seeds)),
                         ("--episodes", full.episodes, reduced.episodes),
                         ("--ratios", spelled(full.speed_ratios), spelled(reduced.speed_ratios)),
                         ("--eval-episodes", full.eval_episodes, reduced.eval_episodes)]:
        assert f"(default {a}; --reduced {b})" in _help_of("experiment", option), option
    assert f"(default {full.out_dir}/)" in _help_of("experiment", "--out")
    assert f"(default {full.runs_dir})" in _help_of("experiment", "--runs")

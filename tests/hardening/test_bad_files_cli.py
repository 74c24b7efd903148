"""User mistakes in files, through the command line: a clear one-line error and exit code 2, never a traceback.

Scenario TOML (`swarm eval --scenario`, `swarm sitl --scenario`), policy checkpoints (`swarm eval --pursuers`,
`swarm sitl --evader`, `swarm fly --policy`, `swarm demo --pursuers`) and run logs (`swarm replay`)."""

from __future__ import annotations

import hashlib
import io
import os
import pickle
import subprocess
import sys

import pytest
import torch

from policies import checkpoint as ckpt
from sim.observe import OBS_DIM
from policies.networks import Actor
from sim.config import ScenarioConfig
from swarm.cli import main

EVAL = ["eval", "--episodes", "1", "--batch", "1", "--no-log"]


def rc_and_err(capsys, argv):
    rc = main(argv)
    err = capsys.readouterr().err
    return rc, err


@pytest.mark.parametrize("name, text, says", [
    ("syntax.toml", "time_limit_s = = 3\n", "not valid TOML"),
    ("garbage.toml", "\x00\x01\xff\xfe[[[", "TOML"),
    ("unknown.toml", "time_limt_s = 30.0\n", "time_limt_s"),
    ("type.toml", "n_nfz = 'six'\n", "n_nfz"),
    ("range.toml", "n_nfz = -1\n", "allowed range"),
    ("nan.toml", "time_limit_s = nan\n", "finite"),
    ("table.toml", "[n_nfz]\nx = 1\n", "n_nfz"),
    ("array.toml", "speed_ratio = [1, 2]\n", "speed_ratio"),
])
def test_bad_scenario_files_are_refused_clearly(tmp_path, capsys, name, text, says):
    path = tmp_path / name
    path.write_text(text, encoding="latin-1")
    for argv in (EVAL + ["--scenario", str(path)], ["sitl", "--base-port", "0", "--scenario", str(path)]):
        rc, err = rc_and_err(capsys, argv)
        assert rc == 2 and says in err and str(path) in err, err
        assert len(err.strip().splitlines()) == 1


def test_unreadable_scenarios_are_refused_clearly(tmp_path, capsys):
    binary = tmp_path / "binary.toml"
    binary.write_bytes(os.urandom(64) + b"\xff\xfe\xfa")
    for path in (tmp_path / "missing.toml", tmp_path, binary):
        rc, err = rc_and_err(capsys, EVAL + ["--scenario", str(path)])
        assert rc == 2 and str(path) in err, err


def test_missing_scenario_keys_take_the_documented_defaults(tmp_path):
    empty = tmp_path / "empty.toml"
    empty.write_text("# nothing set\n")
    assert ScenarioConfig.load(empty) == ScenarioConfig()
    partial = tmp_path / "partial.toml"
    partial.write_text("n_nfz = 2\n")
    assert ScenarioConfig.load(partial) == ScenarioConfig().replace(n_nfz=2)


def _good_checkpoint(path, cfg=None):
    actor = Actor(OBS_DIM, 2, torch.Generator().manual_seed(0))
    return ckpt.save(path, ckpt.actor_payload(actor, "pursuer", cfg or ScenarioConfig()))


def _rehashed(path, payload_bytes):
    """A file with a valid header over `payload_bytes`: tampering by someone who recomputes the hash."""
    path.write_bytes(ckpt.MAGIC + hashlib.sha256(payload_bytes).hexdigest().encode() + b"\n" + payload_bytes)
    return path


def _torch_bytes(obj) -> bytes:
    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


class _Boom:
    """Unpickling this would create a file: a checkpoint must never run code."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def bad_checkpoints(tmp_path):
    good = _good_checkpoint(tmp_path / "good.pt")
    data = good.read_bytes()
    flipped = bytearray(data)
    flipped[len(data) // 2] ^= 0x40
    marker = tmp_path / "pwned"
    wrong_shape = ckpt.actor_payload(Actor(OBS_DIM, 2), "pursuer", ScenarioConfig())
    wrong_shape["actor"] = Actor(12, 2).state_dict()
    no_spec = dict(ckpt.actor_payload(Actor(OBS_DIM, 2), "pursuer", ScenarioConfig()))
    del no_spec["obs_spec"]
    files = {
        "missing.pt": None,
        "empty.pt": b"",
        "random.pt": os.urandom(4096),
        "truncated.pt": data[: len(data) // 2],
        "header-only.pt": ckpt.MAGIC + b"abc",
        "tampered.pt": bytes(flipped),
        "plain-torch.pt": _torch_bytes({"weights": torch.zeros(3)}),
    }
    paths = {}
    for name, content in files.items():
        paths[name] = tmp_path / name
        if content is not None:
            paths[name].write_bytes(content)
    paths["rehashed-garbage.pt"] = _rehashed(tmp_path / "rehashed-garbage.pt", os.urandom(512))
    paths["rehashed-code.pt"] = _rehashed(tmp_path / "rehashed-code.pt", pickle.dumps(_Boom(str(marker))))
    paths["wrong-kind.pt"] = _rehashed(tmp_path / "wrong-kind.pt", _torch_bytes({"kind": "trainer"}))
    paths["no-spec.pt"] = _rehashed(tmp_path / "no-spec.pt", _torch_bytes(no_spec))
    paths["wrong-shape.pt"] = _rehashed(tmp_path / "wrong-shape.pt", _torch_bytes(wrong_shape))
    paths["other-spec.pt"] = _good_checkpoint(tmp_path / "other-spec.pt", ScenarioConfig().replace(radar_range_m=77.0))
    return paths, marker


def test_bad_checkpoints_are_refused_clearly_and_run_no_code(tmp_path, capsys):
    paths, marker = bad_checkpoints(tmp_path)
    for name, path in paths.items():
        for argv in (EVAL + ["--pursuers", str(path)],
                     ["sitl", "--base-port", "0", "--no-log", "--evader", str(path)],
                     ["fly", "--sitl", "3", "--no-log", "--policy", str(path)],
                     ["demo", "--no-log", "--pursuers", str(path)]):
            rc, err = rc_and_err(capsys, argv)
            assert rc == 2 and str(path) in err, (name, argv[0], err)
            assert len(err.strip().splitlines()) == 1, (name, err)
    assert not marker.exists()


@pytest.mark.parametrize("name, content", [
    ("empty.mcap", b""),
    ("random.mcap", os.urandom(4096)),
    ("text.mcap", b"this is not a run log\n" * 20),
    ("magic-then-garbage.mcap", b"\x89MCAP0\r\n" + os.urandom(2048)),
    ("magic-only.mcap", b"\x89MCAP0\r\n"),
])
def test_files_that_are_not_run_logs_are_refused_clearly(tmp_path, capsys, name, content):
    path = tmp_path / name
    path.write_bytes(content)
    rc, err = rc_and_err(capsys, ["replay", str(path), "--rrd", str(tmp_path / "out.rrd")])
    assert rc == 2 and str(path) in err, err
    assert len(err.strip().splitlines()) == 1, err


def test_missing_log_and_directory_are_refused_clearly(tmp_path, capsys):
    for path in (tmp_path / "none.mcap", tmp_path):
        rc, err = rc_and_err(capsys, ["replay", str(path)])
        assert rc == 2 and str(path) in err, err


def test_the_real_entry_point_prints_no_traceback(tmp_path):
    """One run of the installed entry point (the cases above run in-process): a checkpoint with a valid-looking
    header over garbage."""
    bad = tmp_path / "bad.pt"
    bad.write_bytes(ckpt.MAGIC + b"0" * 64 + b"\n" + os.urandom(100))
    proc = subprocess.run([sys.executable, "-m", "swarm.cli", "eval", "--episodes", "1", "--no-log", "--pursuers",
                           str(bad)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.startswith("swarm eval: error: ") and len(proc.stderr.strip().splitlines()) == 1

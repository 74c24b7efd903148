"""Signing keys through the command line: `swarm key`, key files with loose permissions, the bind guard."""

from __future__ import annotations

import os
import stat

from swarm.cli import main
from swarm.signing import load_key_file


def test_swarm_key_new_writes_a_private_32_byte_key_and_refuses_to_overwrite(tmp_path, capsys):
    path = tmp_path / "swarm.key"
    assert main(["key", "new", str(path)]) == 0
    assert stat.S_IMODE(path.stat().st_mode) == 0o600 and len(path.read_bytes()) == 32
    first = path.read_bytes()
    assert "fingerprint" in capsys.readouterr().out
    assert main(["key", "new", str(path)]) == 2
    assert "exists" in capsys.readouterr().err and path.read_bytes() == first
    assert main(["key", "new", "--force", str(path)]) == 0 and path.read_bytes() != first
    assert main(["key", "show", str(path)]) == 0
    hexed = tmp_path / "hex.key"
    hexed.write_text(first.hex() + "\n")
    hexed.chmod(0o600)
    assert load_key_file(hexed) == first


def test_loose_short_and_missing_key_files_are_refused_with_a_clear_message(tmp_path, capsys):
    loose = tmp_path / "loose.key"
    loose.write_bytes(os.urandom(32))
    loose.chmod(0o644)
    assert main(["sitl", "--signing-key", str(loose), "--base-port", "0"]) == 2
    err = capsys.readouterr().err
    assert "group or others" in err and "chmod 600" in err and "Traceback" not in err
    short = tmp_path / "short.key"
    short.write_bytes(b"0123456789")
    short.chmod(0o600)
    assert main(["key", "show", str(short)]) == 2
    assert "32 raw bytes" in capsys.readouterr().err
    assert main(["sitl", "--signing-key", str(tmp_path / "none.key")]) == 2
    assert "swarm key new" in capsys.readouterr().err
    assert main(["sitl", "--signing-passphrase", "caf\u00e9"]) == 2
    assert "ASCII" in capsys.readouterr().err


def test_non_loopback_bind_needs_a_key_or_insecure_bind(capsys):
    assert main(["sitl", "--bind", "0.0.0.0", "--base-port", "0"]) == 2
    err = capsys.readouterr().err
    assert "--insecure-bind" in err and "--signing-key" in err


def test_insecure_bind_warns_and_a_signed_sitl_says_so(tmp_path, capsys):
    scenario = tmp_path / "short.toml"
    scenario.write_text("time_limit_s = 5.0\nn_nfz = 1\n")
    common = ["sitl", "--scenario", str(scenario), "--base-port", "0", "--episodes", "1", "--enemy-delay", "0",
              "--speedup", "100", "--n-pursuers", "3", "--no-log"]
    assert main(common + ["--bind", "0.0.0.0", "--insecure-bind"]) == 0
    captured = capsys.readouterr()
    assert "WARNING" in captured.err and "without signing" in captured.err
    assert "1 episodes" in captured.out
    assert main(common + ["--signing-passphrase", "pass"]) == 0
    captured = capsys.readouterr()
    assert "signing on" in captured.out and "WARNING" not in captured.err

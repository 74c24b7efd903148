"""MAVLink 2 signing keys for the command line: key files, passphrases, and the flags that choose them.

A key is 32 secret bytes. It comes from
- `--signing-key FILE`: a file holding the 32 raw bytes (as `swarm key new` writes it) or 64 hex digits. The file
  must not be readable or writable by group or others (as ssh insists for private keys): `chmod 600 FILE`.
- `--signing-passphrase TEXT`: SHA-256 of the ASCII passphrase, as MAVProxy's `signing setup` / `signing key`
  derive it, so `signing key TEXT` in MAVProxy talks to a vehicle started with the same passphrase. The text is
  visible to other users of the machine in the process list: prefer a key file.
The commands pass the bytes on (`SitlOptions(signing_key=...)`, the bridge); nothing below floor 3 reads files.
Signing itself (the key's size, timestamps, the signed codec) is the MAVLink contract's: `sim.mavlink.signing`.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import secrets
import stat
from pathlib import Path

from sim.mavlink.keys import KEY_BYTES
from swarm.errors import UserError


def passphrase_key(passphrase: str) -> bytes:
    """The 32-byte key of a passphrase: SHA-256 of its ASCII bytes (MAVProxy's passphrase_to_key)."""
    if not passphrase:
        raise UserError("--signing-passphrase: the passphrase is empty")
    try:
        data = passphrase.encode("ascii")
    except UnicodeEncodeError:
        raise UserError("--signing-passphrase: use ASCII characters only (MAVProxy hashes the ASCII bytes, so "
                        "another passphrase would give a key no ground station can derive)") from None
    return hashlib.sha256(data).digest()


def load_key_file(path: str | Path) -> bytes:
    """The key in `path`; UserError if it is missing, loosely permitted, or not 32 bytes (raw or hex)."""
    path = Path(path)
    try:
        info = path.stat()
    except FileNotFoundError:
        raise UserError(f"signing key {path}: no such file (create one with: swarm key new {path})") from None
    except OSError as err:
        raise UserError(f"signing key {path}: {err.strerror or err}") from None
    if not stat.S_ISREG(info.st_mode):
        raise UserError(f"signing key {path}: not a regular file")
    loose = stat.S_IMODE(info.st_mode) & 0o077
    if loose:
        raise UserError(f"signing key {path} is accessible by group or others (mode "
                        f"{stat.S_IMODE(info.st_mode):04o}); a key others can read is no secret. "
                        f"Run: chmod 600 {path}")
    try:
        data = path.read_bytes()
    except OSError as err:
        raise UserError(f"signing key {path}: {err.strerror or err}") from None
    return _parse_key(data, path)


def _parse_key(data: bytes, path: Path) -> bytes:
    if len(data) == KEY_BYTES:
        return data
    text = data.strip()
    if len(text) == 2 * KEY_BYTES:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            pass
    raise UserError(f"signing key {path}: expected {KEY_BYTES} raw bytes or {2 * KEY_BYTES} hex digits, "
                    f"found {len(data)} bytes")


def write_new_key(path: str | Path, overwrite: bool = False) -> bytes:
    """Write a fresh random key to `path` with mode 0600 (refuses an existing file unless `overwrite`)."""
    path = Path(path)
    flags = os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if overwrite else os.O_EXCL)
    key = secrets.token_bytes(KEY_BYTES)
    try:
        fd = os.open(path, flags, 0o600)
    except FileExistsError:
        raise UserError(f"{path} exists; not overwriting a key (--force to replace it)") from None
    except OSError as err:
        raise UserError(f"cannot write {path}: {err.strerror or err}") from None
    try:
        os.fchmod(fd, 0o600)          # also when an existing file is overwritten, whatever the umask
        os.write(fd, key)
    finally:
        os.close(fd)
    return key


def fingerprint(key: bytes) -> str:
    """A short public name of a key (first 8 bytes of its SHA-256, hex): shows which key is in use."""
    return hashlib.sha256(b"swarm signing key\0" + key).hexdigest()[:16]


def add_signing_args(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("MAVLink 2 signing")
    x = g.add_mutually_exclusive_group()
    x.add_argument("--signing-key", metavar="FILE",
                   help="32-byte secret key file (mode 0600; make one with `swarm key new FILE`): sign every frame; "
                        "a signed SITL accepts only correctly signed, fresh frames, the bridge refuses wrongly "
                        "signed telemetry and warns about unsigned telemetry")
    x.add_argument("--signing-passphrase", metavar="TEXT",
                   help="derive the key from a passphrase (SHA-256, as MAVProxy's `signing key TEXT`); visible in "
                        "the process list, so prefer --signing-key")


def key_from_args(args: argparse.Namespace) -> bytes | None:
    """The key the flags name, or None when signing is off."""
    if getattr(args, "signing_key", None):
        return load_key_file(args.signing_key)
    if getattr(args, "signing_passphrase", None) is not None:
        return passphrase_key(args.signing_passphrase)
    return None

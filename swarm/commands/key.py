"""`swarm key`: MAVLink 2 signing keys (`swarm key new FILE`, `swarm key show FILE`)."""

from __future__ import annotations

import argparse


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "key", help="MAVLink 2 signing keys: make one, check one",
        description="A signing key is 32 secret bytes shared by the vehicles and whoever commands them "
                    "(swarm sitl --signing-key FILE, swarm fly --signing-key FILE).")
    sub = p.add_subparsers(dest="key_command", metavar="ACTION", required=True)
    new = sub.add_parser("new", help="write a fresh random key (mode 0600)")
    new.add_argument("file", metavar="FILE")
    new.add_argument("--force", action="store_true", help="replace an existing file")
    new.set_defaults(func=run_new)
    show = sub.add_parser("show", help="check a key file (permissions, size) and print its fingerprint")
    show.add_argument("file", metavar="FILE")
    show.set_defaults(func=run_show)


def run_new(args: argparse.Namespace) -> int:
    from swarm.signing import fingerprint, write_new_key

    key = write_new_key(args.file, overwrite=args.force)
    print(f"wrote a new signing key to {args.file} (mode 0600), fingerprint {fingerprint(key)}")
    return 0


def run_show(args: argparse.Namespace) -> int:
    from swarm.signing import fingerprint, load_key_file

    key = load_key_file(args.file)
    print(f"{args.file}: a valid signing key, fingerprint {fingerprint(key)}")
    return 0

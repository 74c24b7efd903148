"""The run metadata record: what a run was (command, scenario, seed, policy) and what ran it (versions, commit)."""

from __future__ import annotations

import datetime
import hashlib
import importlib.metadata
import json
import platform
import subprocess
from pathlib import Path

from sim.config import ScenarioConfig

PACKAGES = ("swarm", "numpy", "torch", "pymavlink", "mcap", "mcap-protobuf-support", "foxglove-schemas-protobuf",
            "protobuf", "rerun-sdk", "pettingzoo", "gymnasium", "matplotlib")


def package_versions(names: tuple[str, ...] = PACKAGES) -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for name in names:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def git_commit(repo_dir: Path | None = None, paths: tuple[str, ...] = ()) -> str:
    """HEAD of the source tree (with `-dirty` when it has uncommitted changes, in `paths` only if given: the
    files a result depends on), or `unknown`."""
    repo_dir = repo_dir or Path(__file__).resolve().parent.parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo_dir, capture_output=True, text=True,
                              timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", *paths],
                               cwd=repo_dir, capture_output=True, text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{head}-dirty" if dirty else head


def file_sha256(path: str | Path | None) -> str:
    """sha256 of a checkpoint file; empty when there is none (a scripted policy)."""
    if not path or not Path(path).is_file():
        return ""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def run_metadata(command: str, cfg: ScenarioConfig | None = None, seed: int | None = None,
                 policy: str = "", checkpoint_path: str | Path | None = None, extra: dict | None = None) -> dict[str, str]:
    """The `swarm.run` record: a flat map of strings (nested values JSON-encoded)."""
    from logs.schemas import LOG_SCHEMA_VERSION

    record = {
        "log_schema_version": str(LOG_SCHEMA_VERSION),
        "command": command,
        "started_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "scenario_config": json.dumps(cfg.to_dict() if cfg is not None else {}, sort_keys=True),
        "seed": "" if seed is None else str(int(seed)),
        "policy": policy,
        "policy_checkpoint_sha256": file_sha256(checkpoint_path),
        "package_versions": json.dumps(package_versions(), sort_keys=True),
        "git_commit": git_commit(),
        "platform": platform.platform(),
    }
    for key, value in (extra or {}).items():
        record[key] = value if isinstance(value, str) else json.dumps(value, sort_keys=True)
    return record

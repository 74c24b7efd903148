"""What every trainer's run folder starts with, and the documented config field its config classes are made of."""

from __future__ import annotations

import json
from dataclasses import field
from pathlib import Path
from typing import Any


def documented(default: Any, doc: str) -> Any:
    """A dataclass field with its meaning in `metadata["doc"]` (read by the config docs and `--help`)."""
    return field(default=default, metadata={"doc": doc})


def open_run_folder(out: str | Path, config: dict) -> tuple[Path, Path]:
    """Make `out`, write `config.json` and start an empty `metrics.jsonl` (a run writes it from the beginning).
    Returns (out, the metrics path)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps(config, indent=2))
    metrics_path = out / "metrics.jsonl"
    metrics_path.write_text("")
    return out, metrics_path

"""`swarm eval` reproduces the default pursuit policy's held-out figures recorded in docs/RESULTS.md.

The figures are read from the table of the section on the default policy (the one that names the shipped file),
so a change of the default or of its behaviour without new figures fails here. Two rows of that table are flown
again in full (500 episodes each, seed 1000, about 30 s each on 2 cores): the headline (the scripted enemy at the
default speed ratio) and one that loads a shipped enemy checkpoint through its safety layer. Each recorded
capture rate must lie in the 95% interval of the rerun, and the rerun's capture in the recorded interval: the
same episodes give the same counts on one machine, and another CPU's rounding may move a few.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from policies.loader import PRETRAINED

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "docs" / "RESULTS.md"
ENEMIES = {"scripted enemy": "scripted",
           "co-trained enemy + safety layer": "policies/pretrained/cotrained_evader.pt+safety"}
RATE = re.compile(r"([\d.]+)% \[([\d.]+), ([\d.]+)\]")


def recorded_rows() -> dict[tuple[str, float], dict]:
    """(enemy, ratio) -> recorded capture rate, interval and defended rate (percent) from the held-out table of the
    default's section."""
    text = RESULTS.read_text()
    name = PRETRAINED["pursuers"].name
    sections = re.split(r"\n(?=### )", text)
    section = next((s for s in sections if s.startswith("### The default pursuit policy") and name in s), None)
    assert section is not None, f"docs/RESULTS.md has no section '### The default pursuit policy ...' naming {name}"
    rows, in_table = {}, False
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if not line.startswith("|"):
            in_table = False                   # the held-out table is the one headed "default policy: capture"
        elif len(cells) > 2 and cells[2] == "default policy: capture":
            in_table = True
        if not in_table or len(cells) < 4 or cells[0] not in ENEMIES:
            continue
        capture = RATE.fullmatch(cells[2])
        if capture and cells[3].endswith("%"):
            rows[(cells[0], float(cells[1]))] = {"capture": float(capture[1]),
                                                 "ci95": (float(capture[2]), float(capture[3])),
                                                 "defended": float(cells[3].rstrip("%"))}
    return rows


@pytest.mark.parametrize("enemy, ratio", [("scripted enemy", 1.4), ("co-trained enemy + safety layer", 2.0)])
def test_swarm_eval_reproduces_the_recorded_figures_of_the_default_policy(enemy, ratio):
    rows = recorded_rows()
    assert (enemy, ratio) in rows, f"no row '{enemy} | {ratio:g}' in the default's table of docs/RESULTS.md"
    recorded = rows[(enemy, ratio)]
    proc = subprocess.run([sys.executable, "-m", "swarm", "eval", "--evader", ENEMIES[enemy], "--speed-ratio",
                           str(ratio), "--episodes", "500", "--seed", "1000", "--json", "--no-log"],
                          capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr
    body = json.loads(proc.stdout)
    capture, defended = body["success"], body["defended"]
    assert capture["episodes"] == 500
    lo, hi = (100 * x for x in capture["ci95"])
    assert lo <= recorded["capture"] <= hi, (recorded, capture)
    assert recorded["ci95"][0] <= 100 * capture["rate"] <= recorded["ci95"][1], (recorded, capture)
    d_lo, d_hi = (100 * x for x in defended["ci95"])
    assert d_lo <= recorded["defended"] <= d_hi, (recorded, defended)

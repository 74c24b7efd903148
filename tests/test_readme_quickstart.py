"""README.md's Python quickstart runs as it stands: the block between its `<!-- quickstart -->` markers."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def quickstart() -> str:
    text = README.read_text()
    block = re.search(r"<!-- quickstart -->\n```python\n(.*?)```\n<!-- /quickstart -->", text, re.S)
    assert block, "README.md has no ```python block between <!-- quickstart --> and <!-- /quickstart -->"
    return block[1]


def test_the_readme_quickstart_runs_and_prints_what_it_says():
    code = quickstart()
    assert 5 <= len([line for line in code.splitlines() if line.strip()]) <= 20
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, str(README) + ":quickstart", "exec"), {"__name__": "readme_quickstart"})
    promised = re.search(r"print\(.*\)\s+# (.*)", code)[1]           # the comment on the print line
    assert out.getvalue().strip() == promised.strip()

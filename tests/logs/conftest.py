from pathlib import Path

import pytest

from logs.rerun_tools import rerun_env
from tests.logs.runs import write_demo_run


@pytest.fixture(scope="session")
def rr_env(tmp_path_factory):
    """Environment for Rerun's CLI: analytics off, every file it writes under this session's directory."""
    return rerun_env(tmp_path_factory.mktemp("rerun-config"))


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("run") / "run.mcap"
    write_demo_run(path)
    return path

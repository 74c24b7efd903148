from __future__ import annotations

import os

import pytest

from tests.sitl.conftest import cfg, serve  # noqa: F401  (the SITL fixtures: a running Sitl on free ports)

KEY = bytes(range(32))            # a fixed test key; never a real one


@pytest.fixture
def key() -> bytes:
    return KEY


@pytest.fixture
def other_key() -> bytes:
    return os.urandom(32)

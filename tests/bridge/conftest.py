from __future__ import annotations

from tests.sitl.conftest import cfg, serve  # noqa: F401  (the SITL fixtures: a running Sitl on free ports)

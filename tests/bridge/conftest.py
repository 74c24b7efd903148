from __future__ import annotations

import pytest

from policies.scripted import evader
from sim.config import ScenarioConfig
from sim.sitl.server import Sitl, SitlOptions


@pytest.fixture
def cfg() -> ScenarioConfig:
    return ScenarioConfig()


@pytest.fixture
def serve(cfg):
    """serve(**options) -> a running lockstep-capable Sitl on free ports; stopped at teardown."""
    running = []

    def start(evader_policy=evader, scenario=None, world_factory=None, **options):
        opts = SitlOptions(**{"tcp_base_port": 0, **options})
        sitl = Sitl(scenario or cfg, opts, evader_policy, world_factory=world_factory)
        sitl.open()
        running.append((sitl, sitl.start_thread()))
        return sitl

    yield start
    for sitl, thread in running:
        sitl.stop()
        thread.join(5)

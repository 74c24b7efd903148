"""The planning attacker scores its candidates a block of worlds at a time (`planning.BLOCK_WORLDS`): the same
actions, bit for bit, as scoring every world at once, over several steps of episodes with and without a plan; and
`swarm bench enemies` reports each enemy against the world's step."""

import numpy as np
import pytest

from policies import scripted
from policies.enemies import planning
from policies.enemies.feint import FeintingAttacker
from sim.config import ScenarioConfig
from sim.policy import combine
from sim.scenario import sample_worlds
from sim.step import step


@pytest.mark.parametrize("make", [planning.PlanningAttacker, FeintingAttacker])
def test_blocks_change_no_bit(make, monkeypatch):
    cfg = ScenarioConfig(speed_ratio=2.0)
    world = sample_worlds(cfg, np.random.default_rng(5), 45)          # a block of 16, one of 16 and one of 13
    blocked, whole = make(), make()
    for _ in range(6):
        monkeypatch.setattr(planning, "BLOCK_WORLDS", 16)
        a = blocked(world.read_only(), cfg)
        monkeypatch.setattr(planning, "BLOCK_WORLDS", 10 ** 9)
        b = whole(world.read_only(), cfg)
        assert np.array_equal(a, b)
        world, _ = step(world, combine(world, cfg, scripted.pursuers, lambda w, c: a), cfg)


def test_bench_enemies_reports_every_enemy_against_the_world_step(capsys):
    from swarm.bench.enemies import run_bench_enemies

    result = run_bench_enemies(min_time_s=0.05, batch_sizes=(4,))
    names = [r["enemy"] for r in result["rows"]]
    assert names == ["scripted", "planning", "feinting", "planning, one block"]
    for r in result["rows"]:
        assert r["ms_per_step"] > 0 and r["world_steps_per_enemy_step"] > 0
        assert r["world_steps_per_s"] == pytest.approx(4 * 1e3 / r["ms_per_step"])
    assert "x world step" in capsys.readouterr().out

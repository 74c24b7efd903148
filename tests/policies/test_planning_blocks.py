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


def _arrival_plain(reach, qx, qy):
    """`Pursuers.arrival_own_s` as plain expressions (how it read before it wrote into buffers)."""
    nd = qx.ndim - 1
    dx = qx - reach._shape(reach.x_m, nd)
    dy = qy - reach._shape(reach.y_m, nd)
    d = np.sqrt(dx * dx + dy * dy)
    r = reach.capture_radius_m
    inv_d = 1.0 / np.maximum(d, 1e-6)
    cos_off = (dx * reach._shape(reach.cos_h, nd) + dy * reach._shape(reach.sin_h, nd)) * inv_d
    off = (1.0 - cos_off) * (np.pi / 2) - np.minimum(r * inv_d, 1.0)
    t = np.maximum(d - r, 0.0) / reach.speed_max_m_s
    t += reach.turn_s_per_rad * np.maximum(off, 0.0) + reach._shape(reach.accel_loss_s, nd)
    return np.where(d <= r, 0.0, t)


@pytest.mark.parametrize("shape", [(7, 1), (7, 5, 6), (7, 4, 3, 1)])
def test_reach_in_buffers_is_the_plain_formula_bit_for_bit(shape):
    # points [B, ..., U] (each pursuer its own point) or [B, ..., 1] (shared), around the PA
    from policies.enemies.reach import Pursuers

    cfg = ScenarioConfig(speed_ratio=1.4, n_pursuers_min=6, n_pursuers_max=6)
    world = sample_worlds(cfg, np.random.default_rng(2), shape[0])
    reach = Pursuers.of(world, cfg)
    rng = np.random.default_rng(3)
    lead = (shape[0],) + (1,) * (len(shape) - 1)
    qx = (world.pa_center_m[:, 0].reshape(lead) + rng.uniform(-150, 150, shape)).astype(np.float32)
    qy = (world.pa_center_m[:, 1].reshape(lead) + rng.uniform(-150, 150, shape)).astype(np.float32)
    if shape[-1] == 6:                          # some points within capture range of their own pursuer
        qx[:, 0] = reach.x_m + 3.0
        qy[:, 0] = reach.y_m
    got = reach.arrival_own_s(qx, qy)
    want = _arrival_plain(reach, qx, qy)
    assert got.dtype == want.dtype == np.float32
    assert np.array_equal(got, want)
    assert (got == 0).any() == (shape[-1] == 6)

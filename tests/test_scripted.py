"""Behaviour of the scripted baselines: shapes, the enemy's navigation, the pursuit against a naive enemy, cost."""

from __future__ import annotations

import numpy as np
import pytest

from policies.scripted import evader, pursuers
from sim.config import ScenarioConfig
from sim.evaluate import episode_worlds, run_episodes
from sim.policy import combine, steer
from sim.step import step
from sim.world import Outcome, World


def _straight_evader(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """A naive enemy: full speed straight at the PA centre, no avoidance."""
    to_pa = world.pa_center_m - world.pos_m[:, -1]
    heading = np.zeros(world.heading_rad.shape)
    heading[:, -1] = np.arctan2(to_pa[:, 1], to_pa[:, 0])
    return steer(world, cfg, heading, np.full(world.heading_rad.shape, cfg.evader_speed_max_m_s))


def _fly(world: World, cfg: ScenarioConfig, p, e) -> World:
    while not world.done.all():
        world, _ = step(world, combine(world.read_only(), cfg, p, e), cfg)
    return world


@pytest.mark.parametrize("batch", [1, 7])
def test_actions_finite_and_shaped(batch):
    cfg = ScenarioConfig()
    world = episode_worlds(cfg, 5, 0, batch).read_only()
    for fn in (pursuers, evader):
        a = fn(world, cfg)
        assert a.shape == (batch, cfg.n_pursuers_max + 1, 2)
        assert np.isfinite(a).all()
    assert np.all(pursuers(world, cfg)[:, -1] == 0.0)


def test_actions_finite_with_lost_pursuers_and_no_nfz():
    cfg = ScenarioConfig(n_nfz=0)
    world = episode_worlds(cfg, 5, 0, 4)
    alive = world.alive.copy()
    alive[:, :-1] = False                      # every pursuer lost
    alive[0, 0] = True                         # but one in the first world
    world = world.replace(alive=alive).read_only()
    for fn in (pursuers, evader):
        assert np.isfinite(fn(world, cfg)).all()


@pytest.mark.parametrize("ratio", [1.4, 4.0])
def test_enemy_alone_reaches_the_pa_without_nfz_loss(ratio):
    cfg = ScenarioConfig(speed_ratio=ratio)
    world = episode_worlds(cfg, 20, 0, 100)
    alive = world.alive.copy()
    alive[:, :-1] = False                      # no pursuers: only NFZs and the edge stand in the way
    world = _fly(world.replace(alive=alive), cfg, pursuers, evader)
    assert (world.outcome == Outcome.EVADER_LOST).sum() == 0
    assert (world.outcome == Outcome.BREACHED).mean() >= 0.98


def test_enemy_gets_past_a_naive_pursuit_more_often_than_a_straight_enemy():
    """Against pursuers that just chase it, the scripted enemy breaches more than one flying straight in."""
    cfg = ScenarioConfig(speed_ratio=2.0)

    def chase(world: World, c: ScenarioConfig) -> np.ndarray:
        rel = world.pos_m[:, -1:] - world.pos_m
        heading = np.arctan2(rel[..., 1], rel[..., 0])
        return steer(world, c, heading, np.full(world.heading_rad.shape, c.pursuer_speed_max_m_s))

    smart = run_episodes(cfg, chase, evader, 60, 21)["outcome"]
    naive = run_episodes(cfg, chase, _straight_evader, 60, 21)["outcome"]
    assert (smart == Outcome.EVADER_LOST).mean() <= 0.05
    assert (smart == Outcome.BREACHED).mean() > (naive == Outcome.BREACHED).mean() + 0.1


def test_pursuit_beats_a_straight_enemy():
    cfg = ScenarioConfig(speed_ratio=1.4, n_nfz=0)     # no NFZ for the naive enemy to crash into
    out = run_episodes(cfg, pursuers, _straight_evader, 60, 22)
    assert (out["outcome"] == Outcome.CAPTURED).mean() >= 0.9
    assert out["lost"].mean() <= 0.5


def test_pursuit_defends_against_the_scripted_enemy():
    cfg = ScenarioConfig(speed_ratio=1.4)
    out = run_episodes(cfg, pursuers, evader, 40, 23)
    assert (out["outcome"] == Outcome.CAPTURED).mean() >= 0.6
    assert (out["outcome"] != Outcome.BREACHED).mean() >= 0.7


def test_pursuit_holds_the_ring_against_a_three_times_faster_enemy():
    """The intercept window shrinks with the speed ratio: with the fixed 6 s window the enemy broke through at
    ratio 3 in about half the episodes (44% captured on the held-out seeds), with 6.5 s / ratio about 97% are captured."""
    cfg = ScenarioConfig(speed_ratio=3.0)
    out = run_episodes(cfg, pursuers, evader, 40, 24)
    assert (out["outcome"] == Outcome.CAPTURED).mean() >= 0.8


def test_dense_guard_arc_stops_the_early_attacker_at_ratio_4():
    """The co-trained enemy attacks early and goes between guard posts: with the spacing capped at 1.05 rad it
    breached in 13% of these episodes (seed 4000, ratio 4), with the cap at 0.6 rad in 2.5%."""
    from policies.loader import PRETRAINED_DIR, load_policy

    cfg = ScenarioConfig(speed_ratio=4.0)
    enemy = load_policy(str(PRETRAINED_DIR / "cotrained_evader.pt"), cfg, "evader")
    out = run_episodes(cfg, pursuers, enemy, 120, 4000)
    assert (out["outcome"] == Outcome.BREACHED).mean() <= 0.06


def test_batched_actions_equal_one_world_at_a_time():
    """Each world's actions depend on that world alone: a batch gives what its worlds give one by one."""
    cfg = ScenarioConfig()
    big = episode_worlds(cfg, 3, 0, 40)
    for fn in (pursuers, evader):
        batch = fn(big.read_only(), cfg)
        assert batch.shape == (40, cfg.n_pursuers_max + 1, 2)
        for b in (0, 7, 39):
            np.testing.assert_allclose(fn(big.index(b).read_only(), cfg)[0], batch[b], rtol=0, atol=1e-12)

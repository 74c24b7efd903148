"""The enemy's safety layer (`policies.safety`): it saves an enemy that would fly off the battlefield or into an
NFZ, leaves every other action alone, and is reached through the `SPEC+safety` policy spec."""

from __future__ import annotations

import numpy as np
import pytest

from policies.loader import PRETRAINED_DIR, PolicySpecError, load_policy
from policies.safety import shield_evader, shielded
from policies.scripted import pursuers as scripted_pursuers
from sim.config import ScenarioConfig
from sim.evaluate import episode_worlds, run_episodes
from sim.policy import combine, steer
from sim.step import step
from sim.world import Outcome, World


def _straight(world: World, cfg: ScenarioConfig) -> np.ndarray:
    """An enemy that flies straight on at full speed, whatever is ahead."""
    return steer(world, cfg, world.heading_rad, np.full(world.heading_rad.shape, cfg.evader_speed_max_m_s))


def _alone(cfg: ScenarioConfig, batch: int, x_m: float, y_m: float, heading_rad: float) -> World:
    """Worlds with the enemy alone (no pursuer alive) at (x, y) ENU, flying `heading_rad` at full speed, and the
    PA out of its way in the south-west corner."""
    world = episode_worlds(cfg, 5, 0, batch)
    alive = world.alive.copy()
    alive[:, :-1] = False
    pos, heading, speed = world.pos_m.copy(), world.heading_rad.copy(), world.speed_m_s.copy()
    pos[:, -1] = (x_m, y_m)
    heading[:, -1] = heading_rad
    speed[:, -1] = cfg.evader_speed_max_m_s
    pa = np.tile([40.0, 40.0], (batch, 1))
    return world.replace(alive=alive, pos_m=pos, heading_rad=heading, speed_m_s=speed, pa_center_m=pa,
                         pa_radius_m=np.full(batch, 10.0))


def _fly(world: World, cfg: ScenarioConfig, enemy, steps: int) -> World:
    for _ in range(steps):
        world, _ = step(world, combine(world.read_only(), cfg, scripted_pursuers, enemy), cfg)
    return world


@pytest.mark.parametrize("ratio", [1.4, 4.0])
def test_layer_turns_an_enemy_away_from_the_battlefield_edge(ratio):
    cfg = ScenarioConfig(speed_ratio=ratio, n_nfz=0)
    world = _alone(cfg, 3, cfg.width_m - 60.0, cfg.height_m / 2, 0.0)      # 60 m from the east edge, heading east
    raw = _fly(world, cfg, _straight, 200)
    assert (raw.outcome == Outcome.EVADER_LOST).all()
    safe = _fly(world, cfg, shielded(_straight), 200)
    assert (safe.outcome == Outcome.RUNNING).all() and safe.alive[:, -1].all()


def test_layer_takes_an_enemy_round_an_nfz():
    cfg = ScenarioConfig(n_nfz=1)
    world = _alone(cfg, 2, 200.0, 250.0, 0.0)
    world = world.replace(nfz_center_m=np.tile([[300.0, 250.0]], (2, 1, 1)), nfz_radius_m=np.full((2, 1), 30.0),
                          nfz_present=np.ones((2, 1), bool))
    raw = _fly(world, cfg, _straight, 100)
    assert (raw.outcome == Outcome.EVADER_LOST).all()
    safe = _fly(world, cfg, shielded(_straight), 300)
    assert safe.alive[:, -1].all()
    edge = np.hypot(*(safe.pos_m[:, -1] - (300.0, 250.0)).T) - 30.0
    assert (edge > cfg.danger_dist_m).all()


def test_layer_keeps_every_action_that_leaves_a_way_out():
    cfg = ScenarioConfig()
    rng = np.random.default_rng(0)
    world = episode_worlds(cfg, 9, 0, 64)
    pos = world.pos_m.copy()
    pos[:, -1] = rng.uniform(60.0, cfg.width_m - 60.0, (64, 2))
    world = world.replace(pos_m=pos).read_only()
    actions = rng.uniform(-1, 1, (64, cfg.n_pursuers_max + 1, 2)) * (cfg.accel_max_m_s2, cfg.heading_rate_max_rad_s)
    out = shield_evader(world, cfg, actions)
    np.testing.assert_array_equal(out[:, :-1], actions[:, :-1])          # the pursuers' rows: untouched
    # an enemy 60 m from every edge has a way out after any action: every such action is kept
    edge = np.minimum(world.pos_m[:, -1], (cfg.width_m, cfg.height_m) - world.pos_m[:, -1]).min(axis=1)
    nfz = (np.hypot(*(world.nfz_center_m - world.pos_m[:, -1:]).transpose(2, 0, 1)) - world.nfz_radius_m)
    far = (edge >= 60.0) & (np.where(world.nfz_present, nfz, np.inf).min(axis=1) > 60.0)
    assert far.sum() > 10
    np.testing.assert_array_equal(out[far, -1], actions[far, -1])
    assert np.isfinite(out).all()


def test_cotrained_enemy_with_the_layer_is_never_lost_by_itself():
    """The co-trained enemy crashes itself in some of these episodes (seed 3000, ratio 1.4); with the layer,
    in none, and the pursuit captures at least as often."""
    cfg = ScenarioConfig()
    spec = str(PRETRAINED_DIR / "cotrained_evader.pt")
    raw = run_episodes(cfg, scripted_pursuers, load_policy(spec, cfg, "evader"), 120, 3000)["outcome"]
    safe = run_episodes(cfg, scripted_pursuers, load_policy(spec + "+safety", cfg, "evader"), 120, 3000)["outcome"]
    assert (raw == Outcome.EVADER_LOST).sum() >= 4
    assert (safe == Outcome.EVADER_LOST).sum() == 0
    assert (safe == Outcome.CAPTURED).sum() >= (raw == Outcome.CAPTURED).sum()


def test_safety_suffix_is_for_the_enemy_only():
    with pytest.raises(PolicySpecError, match="enemy's safety layer"):
        load_policy("scripted+safety", ScenarioConfig(), "pursuers")
    assert callable(load_policy("scripted+safety", ScenarioConfig(), "evader"))

"""The hunting variant of the scripted pursuit (`policies.hunting`): it is the scripted pursuit until the enemy
stands off, then the nearest pursuer chases it while the rest guard, and it catches an enemy that waits."""

from __future__ import annotations

import numpy as np
import pytest

from policies import hunting, scripted
from policies.loader import PRETRAINED_DIR, PolicySpecError, load_policy
from sim.config import ScenarioConfig
from sim.evaluate import episode_worlds, run_episodes
from sim.world import Outcome, World


def _standing_off(cfg: ScenarioConfig, batch: int, n_pursuers: int, step: int, outside_m: float = 120.0) -> World:
    """Worlds at episode step `step` with `n_pursuers` alive and the enemy `outside_m` outside the PA edge, on
    the side of the PA toward the battlefield centre (so it is inside the battlefield)."""
    world = episode_worlds(cfg.replace(n_pursuers_min=n_pursuers, n_pursuers_max=n_pursuers), 4, 0, batch)
    inward = np.array([cfg.width_m / 2, cfg.height_m / 2]) - world.pa_center_m
    inward /= np.maximum(np.linalg.norm(inward, axis=1, keepdims=True), 1e-9)
    inward[np.linalg.norm(inward, axis=1) < 0.5] = (1.0, 0.0)          # a PA at the centre
    pos = world.pos_m.copy()
    pos[:, -1] = world.pa_center_m + (world.pa_radius_m + outside_m)[:, None] * inward
    assert (pos[:, -1] > 0).all() and (pos[:, -1] < (cfg.width_m, cfg.height_m)).all()
    return world.replace(pos_m=pos, step=np.full(batch, step))


def test_it_is_the_scripted_pursuit_until_the_enemy_stands_off():
    cfg = ScenarioConfig()
    early = _standing_off(cfg, 8, 5, step=int(hunting.WAIT_S / cfg.dt_s) - 1).read_only()
    np.testing.assert_array_equal(hunting.pursuers(early, cfg), scripted.pursuers(early, cfg))
    fast = ScenarioConfig(speed_ratio=2.0)        # above CLOSE_MAX_RATIO only an enemy STAND_OFF_M out is hunted
    near = _standing_off(fast, 8, 5, step=400, outside_m=hunting.STAND_OFF_M - 10).read_only()
    assert not hunting.hunters(near, fast).any()
    np.testing.assert_array_equal(hunting.pursuers(near, fast), scripted.pursuers(near, fast))
    far = _standing_off(fast, 8, 5, step=400, outside_m=hunting.STAND_OFF_M + 10).read_only()
    assert (hunting.hunters(far, fast).sum(axis=1) == 1).all()


def test_the_nearest_pursuer_hunts_and_the_rest_guard_as_a_smaller_team():
    cfg = ScenarioConfig(n_nfz=0)
    between = (hunting.CLOSE_STAND_OFF_M + hunting.STAND_OFF_M) / 2      # 90 m: close enough for 4 up, not for 3
    for team, outside_m, n_hunters in ((2, 200.0, 0), (3, between, 0), (3, 200.0, 1), (4, between, 1),
                                       (5, between, 1), (6, between, 1)):
        world = _standing_off(cfg, 6, team, step=400, outside_m=outside_m).read_only()
        hunt = hunting.hunters(world, cfg)
        assert (hunt.sum(axis=1) == n_hunters).all(), (team, outside_m)
        if not n_hunters:
            continue
        U = world.n_pursuer_slots
        dist = np.where(world.alive[:, :U], np.linalg.norm(world.pos_m[:, :U] - world.pos_m[:, -1:], axis=-1), np.inf)
        nearest = np.sort(dist, axis=1)[:, :n_hunters].max(axis=1)
        assert (np.where(hunt, dist, 0.0).max(axis=1) <= nearest).all()          # the nearest ones
        actions = hunting.pursuers(world, cfg)
        rest = world.alive.copy()
        rest[:, :U] &= ~hunt
        ring = scripted.pursuers(world.replace(alive=rest).read_only(), cfg)
        guards = rest[:, :U]
        np.testing.assert_array_equal(actions[:, :U][guards], ring[:, :U][guards])
        # a hunter turns toward where the enemy will be (its lead point): the heading rate closes that error
        e_vel = world.speed_m_s[:, -1, None] * np.stack([np.cos(world.heading_rad[:, -1]),
                                                          np.sin(world.heading_rad[:, -1])], axis=-1)
        lead = world.pos_m[:, -1:] + e_vel[:, None] * (dist / (cfg.pursuer_speed_max_m_s
                                                               + cfg.evader_speed_max_m_s))[..., None]
        to_lead = np.arctan2(*(lead - world.pos_m[:, :U]).transpose(2, 0, 1)[::-1])
        error = np.angle(np.exp(1j * (to_lead - world.heading_rad[:, :U])))
        turning = np.abs(error) > 0.05
        assert (np.sign(actions[:, :U, 1]) == np.sign(error))[hunt & turning].all()


def test_hunters_catch_the_enemy_that_waits_outside_the_ring():
    """The enemy trained through the safety layer waits outside the ring: on these episodes (seed 3000, 300
    episodes) the ring alone captured 61% at ratio 1.4, with a hunter 98.7%."""
    cfg = ScenarioConfig()
    enemy = load_policy(str(PRETRAINED_DIR / "cotrained_safe_evader.pt"), cfg, "evader")
    ring = run_episodes(cfg, scripted.pursuers, enemy, 80, 3000)["outcome"]
    hunt = run_episodes(cfg, hunting.pursuers, enemy, 80, 3000)["outcome"]
    assert (hunt == Outcome.CAPTURED).mean() >= (ring == Outcome.CAPTURED).mean() + 0.15
    assert (hunt == Outcome.BREACHED).sum() <= 2


def test_hunting_is_a_pursuer_spec():
    cfg = ScenarioConfig()
    assert load_policy("hunting", cfg, "pursuers") is hunting.pursuers
    with pytest.raises(PolicySpecError, match="the enemy has none"):
        load_policy("hunting", cfg, "evader")

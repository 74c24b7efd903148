"""sim.derived: the tables derived from a config are computed once per config object, equal what the arithmetic
gives directly, and never written into the (frozen) config."""

import gc
import math
import pickle

import numpy as np

from sim import derived as derived_mod, encircle, guard, rewards, world as world_mod
from sim.config import ScenarioConfig
from sim.evaluate import episode_worlds
from sim.observe import observe
from sim.step import step


def _fly(cfg: ScenarioConfig, steps: int = 5) -> None:
    world = episode_worlds(cfg, 3, 0, 8)
    for _ in range(steps):
        actions = np.zeros((world.batch_size, world.n_agents, 2))
        world, _ = step(world, actions, cfg)
        observe(world, cfg)


def test_building_and_stepping_a_world_leaves_the_config_as_it_was():
    cfg = ScenarioConfig(speed_ratio=1.7)
    keys = set(cfg.__dict__)
    guard.guard_posts(episode_worlds(cfg, 1, 0, 2), cfg)
    _fly(cfg)
    assert set(cfg.__dict__) == keys
    assert not any(k.endswith("_cache") for k in vars(cfg))
    assert pickle.loads(pickle.dumps(cfg)).__dict__.keys() == keys


def test_the_tables_equal_the_arithmetic():
    cfg = ScenarioConfig(speed_ratio=1.7, encircle_radius_m=7.0)
    _fly(cfg)
    d = derived_mod.derived(cfg)
    U = cfg.n_pursuer_slots
    lo, hi = world_mod.speed_limits(cfg, U + 1)
    assert lo.tolist() == [cfg.pursuer_speed_min_m_s] * U + [cfg.evader_speed_min_m_s]
    assert hi.tolist() == [cfg.pursuer_speed_max_m_s] * U + [cfg.speed_ratio * cfg.pursuer_speed_max_m_s]
    assert d.speed_limits[U + 1] is world_mod.speed_limits(cfg, U + 1)          # computed once
    chords = encircle.chord_table(cfg, U)
    for n in range(U + 1):
        for gap in range(U + 1):
            assert chords[n, gap] == 2 * cfg.encircle_radius_m * abs(math.sin(math.pi * gap / max(n, 1)))
    assert d.chord_table[U] is chords
    w = rewards._weights(cfg, U)
    assert w[:, 0].tolist() == [cfg.c_all, cfg.c_danger, cfg.c_bound * cfg.bound_reward, 1.0]
    assert w[:, U].tolist() == [cfg.evader_b_all, cfg.evader_b_danger, cfg.evader_b_bound * cfg.bound_reward, -1.0]
    posts, penalty = guard._post_tables(cfg, U)
    assert d.guard_post_tables[U][0] is posts
    assert penalty.tolist() == [[0.0 if s < max(n, 1) else math.inf for n in range(U + 1)] for s in range(U)]
    for table in (lo, hi, chords, w, posts, penalty):
        assert not table.flags.writeable


def test_equal_configs_get_equal_tables_of_their_own_and_a_collected_config_leaves_none():
    a, b = ScenarioConfig(), ScenarioConfig()
    assert a == b
    assert derived_mod.derived(a) is not derived_mod.derived(b)
    assert np.array_equal(encircle.chord_table(a, 6), encircle.chord_table(b, 6))
    before = derived_mod.cached_configs()
    c = ScenarioConfig(speed_ratio=2.0)
    _fly(c, 1)
    assert derived_mod.cached_configs() == before + 1
    del c
    gc.collect()
    assert derived_mod.cached_configs() == before

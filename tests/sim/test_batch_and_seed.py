import numpy as np

from sim.config import ScenarioConfig
from sim.env import BatchedPursuitEnv
from sim.observe import observe
from sim.scenario import reset_where, sample_worlds
from sim.step import step
from sim.world import World

CFG = ScenarioConfig()


def _chase_actions(world: World, rng) -> np.ndarray:
    d = world.pos_m[:, -1:] - world.pos_m
    want = np.arctan2(d[..., 1], d[..., 0])
    to_pa = world.pa_center_m - world.pos_m[:, -1]
    want[:, -1] = np.arctan2(to_pa[:, 1], to_pa[:, 0])
    rate = ((want - world.heading_rad + np.pi) % (2 * np.pi) - np.pi) / CFG.dt_s
    return np.stack([np.ones_like(rate), rate], -1) + rng.normal(0, 0.3, rate.shape + (2,))


def test_batched_world_equals_single_worlds():
    batch = sample_worlds(CFG, np.random.default_rng(3), 6)
    singles = [batch.index(b) for b in range(6)]
    rng = np.random.default_rng(9)
    for _ in range(150):
        actions = _chase_actions(batch, rng)
        batch, res = step(batch, actions, CFG)
        obs = observe(batch, CFG, res.geometry)
        for b in range(6):
            singles[b], r1 = step(singles[b], actions[b:b + 1], CFG)
            np.testing.assert_array_equal(singles[b].pos_m[0], batch.pos_m[b])
            np.testing.assert_array_equal(singles[b].alive[0], batch.alive[b])
            np.testing.assert_array_equal(singles[b].outcome[0], batch.outcome[b])
            np.testing.assert_allclose(r1.rewards[0], res.rewards[b], rtol=0, atol=1e-12)
            np.testing.assert_array_equal(observe(singles[b], CFG)[0], obs[b])
    assert batch.done.any() or batch.alive.sum() < batch.present.sum()  # the run saw events


def test_same_seed_same_episode():
    def run(seed):
        env = BatchedPursuitEnv(CFG, 8, seed=seed)
        obs = [env.reset()]
        rng = np.random.default_rng(0)
        rewards = []
        for _ in range(200):
            o, r, *_ = env.step(_chase_actions(env.world, rng))
            obs.append(o)
            rewards.append(r)
        return np.array(obs), np.array(rewards)

    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[0][0], c[0][0])


def test_scenarios_have_no_overlaps():
    w = sample_worlds(CFG, np.random.default_rng(0), 500)
    assert w.nfz_present.all()
    d_pa = np.linalg.norm(w.nfz_center_m - w.pa_center_m[:, None], axis=-1)
    assert np.all(d_pa >= w.nfz_radius_m + w.pa_radius_m[:, None])
    d_uav = np.linalg.norm(w.nfz_center_m[:, None] - w.pos_m[:, :, None], axis=-1)  # [B, A, K]
    assert np.all((d_uav > w.nfz_radius_m[:, None]) | ~w.present[..., None])
    d_enemy = np.linalg.norm(w.pos_m[:, -1] - w.pa_center_m, axis=-1)
    assert np.all(d_enemy >= CFG.evader_spawn_min_dist_m)
    d_p = np.linalg.norm(w.pos_m[:, :-1] - w.pa_center_m[:, None], axis=-1)
    assert np.all((d_p <= CFG.pursuer_spawn_radius_m + 1e-9) | ~w.present[:, :-1])
    counts = w.n_pursuers
    assert counts.min() == 3 and counts.max() == 6
    assert np.all((w.pos_m >= 0) & (w.pos_m <= 500))


def test_reset_where_touches_only_masked_worlds():
    w = sample_worlds(CFG, np.random.default_rng(0), 4)
    mask = np.array([False, True, False, True])
    new = reset_where(w, mask, CFG, np.random.default_rng(1))
    assert np.array_equal(new.pos_m[~mask], w.pos_m[~mask])
    assert not np.array_equal(new.pos_m[mask], w.pos_m[mask])


def test_env_auto_resets_finished_worlds():
    env = BatchedPursuitEnv(CFG, 16, seed=0)
    env.reset()
    rng = np.random.default_rng(0)
    seen_done = False
    for _ in range(400):
        obs, rewards, terminated, truncated, info = env.step(_chase_actions(env.world, rng))
        assert not env.world.done.any()  # finished worlds never linger
        if info["done"].any():
            seen_done = True
            d = info["done"]
            assert np.all(info["final_outcome"][d] != 0)
            assert np.all(terminated[d] | truncated[d, None] | ~info["acting"][d])
            assert np.all(env.world.step[d] == 0)
            assert not np.array_equal(info["final_obs"][d], obs[d])
    assert seen_done

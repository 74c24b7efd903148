import numpy as np
from pettingzoo.test import parallel_api_test, parallel_seed_test

from sim.config import ScenarioConfig
from sim.observe import OBS_DIM
from sim.pettingzoo_env import PursuitParallelEnv


def test_parallel_api():
    parallel_api_test(PursuitParallelEnv(), num_cycles=300)


def test_parallel_seed():
    parallel_seed_test(lambda: PursuitParallelEnv())


def test_agents_and_render():
    env = PursuitParallelEnv(ScenarioConfig(n_pursuers_min=4, n_pursuers_max=4), render_mode="rgb_array")
    obs, infos = env.reset(seed=3)
    assert env.agents == ["pursuer_0", "pursuer_1", "pursuer_2", "pursuer_3", "evader_0"]
    assert all(o.shape == (OBS_DIM,) and o.dtype == np.float32 for o in obs.values())
    img = env.render()
    assert img.shape[2] == 3 and img.dtype == np.uint8
    # The picture shows the battlefield: red (enemy), blue (pursuers) and green (PA) pixels are all there.
    red = (img[..., 0] > 180) & (img[..., 1] < 90) & (img[..., 2] < 90)
    blue = (img[..., 2] > 150) & (img[..., 0] < 80)
    green = (img[..., 1] > 150) & (img[..., 0] < 180) & (img[..., 2] < 180) & (img[..., 1] - img[..., 0] > 30)
    assert red.sum() > 5 and blue.sum() > 5 and green.sum() > 50


def test_episode_ends_with_outcome():
    env = PursuitParallelEnv()
    env.reset(seed=0)
    steps = 0
    while env.agents:
        _, _, terms, truncs, infos = env.step({a: np.zeros(2, np.float32) for a in env.agents})
        steps += 1
    assert "outcome" in infos["evader_0"]
    assert steps <= env.cfg.max_steps

import math

import numpy as np
import pytest

from sim.config import ScenarioConfig
from sim.kinematics import integrate
from sim.step import ActionError, step
from sim.world import build_world


def test_eq2_by_hand():
    # v' = v + a dt ; alpha' = alpha + w dt ; x' = x + v' cos(alpha') dt ; y' = y + v' sin(alpha') dt
    pos, speed, heading = integrate(np.array([10.0, 20.0]), np.array(2.0), np.array(0.5), np.array(0.4),
                                    np.array(0.2), 0.5, 1.0, 2.5)
    v = 2.0 + 0.4 * 0.5
    a = 0.5 + 0.2 * 0.5
    assert speed == pytest.approx(v)
    assert heading == pytest.approx(a)
    assert pos[0] == pytest.approx(10.0 + v * math.cos(a) * 0.5)
    assert pos[1] == pytest.approx(20.0 + v * math.sin(a) * 0.5)


def test_speed_clipped_to_range():
    _, fast, _ = integrate(np.zeros(2), np.array(2.4), np.array(0.0), np.array(1.0), np.array(0.0), 0.5, 1.0, 2.5)
    _, slow, _ = integrate(np.zeros(2), np.array(1.1), np.array(0.0), np.array(-1.0), np.array(0.0), 0.5, 1.0, 2.5)
    assert fast == 2.5 and slow == 1.0


def _one_pursuer_world(cfg):
    return build_world(cfg, [[100.0, 100.0]], 2.0, 0.0, [400.0, 400.0], 2.0, 0.0, [250.0, 250.0])


def test_step_clips_out_of_range_actions():
    cfg = ScenarioConfig()
    world = _one_pursuer_world(cfg)
    actions = np.zeros((1, world.n_agents, 2))
    actions[0, 0] = [50.0, -9.0]  # far beyond +-1 m/s^2 and +-pi/6 rad/s
    after, _ = step(world, actions, cfg)
    assert after.speed_m_s[0, 0] == pytest.approx(2.0 + cfg.accel_max_m_s2 * cfg.dt_s)
    assert after.heading_rad[0, 0] == pytest.approx(-cfg.heading_rate_max_rad_s * cfg.dt_s)


def test_nan_action_names_the_agent():
    cfg = ScenarioConfig()
    world = _one_pursuer_world(cfg)
    actions = np.zeros((1, world.n_agents, 2))
    actions[0, -1, 1] = np.nan
    with pytest.raises(ActionError, match="evader_0"):
        step(world, actions, cfg)
    actions[0, -1, 1] = 0.0
    actions[0, 0, 0] = np.inf
    with pytest.raises(ActionError, match="pursuer_0"):
        step(world, actions, cfg)


def test_nan_in_an_absent_slot_is_ignored():
    cfg = ScenarioConfig()
    world = _one_pursuer_world(cfg)  # slots 1..5 absent
    actions = np.zeros((1, world.n_agents, 2))
    actions[0, 3] = np.nan
    step(world, actions, cfg)


def test_wrong_action_shape():
    cfg = ScenarioConfig()
    world = _one_pursuer_world(cfg)
    with pytest.raises(ActionError, match="shape"):
        step(world, np.zeros((1, 3, 2)), cfg)

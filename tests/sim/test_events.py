import math

import numpy as np
import pytest

from sim.config import ScenarioConfig
from sim.step import step
from sim.world import Outcome, build_world

CFG = ScenarioConfig(n_nfz=2)


def _world(pursuers, evader=((450.0, 450.0), 2.0, 0.0), nfz_c=(), nfz_r=(), pa=(100.0, 100.0), step_=0):
    pos = [p[0] for p in pursuers]
    return build_world(CFG, pos, [p[1] for p in pursuers], [p[2] for p in pursuers], evader[0], evader[1],
                       evader[2], pa, nfz_center_m=nfz_c, nfz_radius_m=nfz_r, step=step_)


def _zero(world):
    return np.zeros((1, world.n_agents, 2))


def test_capture():
    w = _world([((300.0, 300.0), 2.0, 0.0), ((100.0, 400.0), 1.0, 0.0)], evader=((312.0, 300.0), 2.0, 0.0))
    after, res = step(w, _zero(w), CFG)  # gap closes from 12 m to 12 m + 1 - 1 ... both move east
    assert after.outcome[0] == Outcome.RUNNING
    w = _world([((300.0, 300.0), 2.0, 0.0), ((100.0, 400.0), 1.0, 0.0)], evader=((311.0, 300.0), 2.0, math.pi))
    after, res = step(w, _zero(w), CFG)  # closing at 4 m/s for 0.5 s: 11 -> 9 m
    assert after.outcome[0] == Outcome.CAPTURED
    assert res.rewards[0, 0] > 40 and res.rewards[0, -1] < -40  # terminal rewards


def test_breach():
    w = _world([((400.0, 400.0), 1.0, 0.0)], evader=((131.0, 100.0), 2.0, math.pi))
    after, res = step(w, _zero(w), CFG)
    assert after.outcome[0] == Outcome.BREACHED
    assert res.rewards[0, -1] > 40 and res.rewards[0, 0] < -40


def test_capture_wins_over_breach_in_the_same_step():
    w = _world([((125.0, 100.0), 1.0, 0.0)], evader=((131.0, 100.0), 2.0, math.pi))
    after, _ = step(w, _zero(w), CFG)
    assert after.outcome[0] == Outcome.CAPTURED


def test_nfz_collision_removes_the_pursuer_and_the_episode_goes_on():
    w = _world([((200.0, 200.0), 2.0, 0.0), ((100.0, 400.0), 1.0, 0.0)],
               nfz_c=[[223.0, 200.0]], nfz_r=[20.0])  # edge 3 m ahead, 1 m after the step: within d_danger
    assert w.n_slots[0] == 2
    after, res = step(w, _zero(w), CFG)
    assert res.lost[0].tolist()[:2] == [True, False]
    assert not after.alive[0, 0] and after.outcome[0] == Outcome.RUNNING
    assert after.n_slots[0] == 1 and after.slot[0, 0] == -1 and after.slot[0, 1] == 0
    assert res.rewards[0, 0] <= CFG.collision_reward
    # A lost pursuer no longer moves or earns.
    again, res2 = step(after, _zero(after), CFG)
    assert again.pos_m[0, 0].tolist() == after.pos_m[0, 0].tolist() and res2.rewards[0, 0] == 0.0


def test_pursuers_collide_with_each_other():
    w = _world([((200.0, 200.0), 1.0, 0.0), ((203.0, 200.0), 1.0, math.pi), ((100.0, 400.0), 1.0, 0.0)])
    after, res = step(w, _zero(w), CFG)  # 3 m apart closing at 2 m/s: 2 m after the step
    assert res.lost[0, :3].tolist() == [True, True, False]
    assert after.outcome[0] == Outcome.RUNNING


def test_out_of_bounds_costs_r_bound_and_the_uav():
    w = _world([((0.5, 200.0), 2.0, math.pi), ((100.0, 400.0), 1.0, 0.0)])
    after, res = step(w, _zero(w), CFG)
    assert res.events.out_of_bounds[0, 0] and not after.alive[0, 0]
    assert res.rewards[0, 0] <= CFG.bound_reward


def test_evader_lost_in_an_nfz():
    w = _world([((400.0, 100.0), 1.0, 0.0)], evader=((300.0, 300.0), 2.0, 0.0), nfz_c=[[322.0, 300.0]],
               nfz_r=[20.0])
    after, _ = step(w, _zero(w), CFG)
    assert after.outcome[0] == Outcome.EVADER_LOST


def test_time_limit():
    w = _world([((400.0, 100.0), 1.0, 0.0)], evader=((300.0, 300.0), 2.0, 0.0), step_=CFG.max_steps - 2)
    after, _ = step(w, _zero(w), CFG)
    assert after.outcome[0] == Outcome.RUNNING
    after, _ = step(after, _zero(after), CFG)
    assert after.outcome[0] == Outcome.TIMEOUT


def test_finished_worlds_stay_put():
    w = _world([((125.0, 100.0), 1.0, 0.0)], evader=((131.0, 100.0), 2.0, math.pi))
    done, _ = step(w, _zero(w), CFG)
    again, res = step(done, _zero(done), CFG)
    assert np.array_equal(again.pos_m, done.pos_m) and again.step[0] == done.step[0]
    assert np.all(res.rewards == 0)

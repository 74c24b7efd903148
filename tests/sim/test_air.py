"""The batched imperfect world (`sim.air`): each part does what the SITL and the bridge do, and an episode flies the
same in any batch."""

import math

import numpy as np
import pytest

from sim.air import AirRanges, AirState, episode_generators
from sim.config import ScenarioConfig
from sim.evaluate import run_episodes
from sim.scenario import sample_worlds
from sim.step import step
from policies import hunting, scripted

CFG = ScenarioConfig()


def _world(b=4):
    return sample_worlds(CFG, np.random.default_rng(5), b)


def _sky(ranges, world):
    return AirState.draw(ranges, episode_generators(3, range(world.batch_size)), world.n_agents)


def _ground_velocity(world):
    return world.speed_m_s[..., None] * np.stack([np.cos(world.heading_rad), np.sin(world.heading_rad)], -1)


def test_still_air_shows_the_world_as_it_is():
    world = _world()
    seen = _sky(AirRanges(), world).perceive(world, CFG)
    np.testing.assert_array_equal(seen.pos_m, world.pos_m)
    np.testing.assert_allclose(seen.speed_m_s, world.speed_m_s, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.cos(seen.heading_rad - world.heading_rad), 1.0, rtol=0, atol=1e-12)


def test_the_wind_shows_in_the_ground_velocity_and_pushes_every_flying_uav():
    world = _world()
    sky = _sky(AirRanges.fixed(wind_m_s=2.0), world)
    wind = sky.wind_now()
    np.testing.assert_allclose(np.hypot(wind[:, 0], wind[:, 1]), 2.0)
    assert len({round(float(math.atan2(w[1], w[0])), 6) for w in wind}) == len(wind)   # a direction per episode
    seen = sky.perceive(world, CFG)                          # wind-aware: the air velocity (estimate = wind)
    np.testing.assert_allclose(_ground_velocity(seen), _ground_velocity(world), atol=1e-12)
    unaware = _sky(AirRanges.fixed(wind_m_s=2.0, wind_aware=False), world).perceive(world, CFG)
    np.testing.assert_allclose(_ground_velocity(unaware), _ground_velocity(world) + wind[:, None], atol=1e-12)
    actions = np.zeros(world.pos_m.shape)
    after, _ = step(world, actions, CFG)
    pushed = sky.drift(world, after, CFG)
    flying = after.alive & ~after.done[:, None]
    assert flying.any()
    np.testing.assert_allclose((pushed.pos_m - after.pos_m)[flying], np.broadcast_to(
        wind[:, None] * CFG.dt_s, after.pos_m.shape)[flying], atol=1e-12)
    np.testing.assert_array_equal(pushed.pos_m[~flying], after.pos_m[~flying])


@pytest.mark.parametrize("wind_aware", [False, True])
def test_a_velocity_setpoint_is_tracked_over_the_ground_in_the_wind(wind_aware):
    """In a 1 m/s crosswind a pursuer flies 1.8 m/s east through the air, (1.8, 1.0) over the ground. Holding
    (no acceleration, no turn) keeps that ground velocity either way. Accelerating at 1 m/s^2 for a 0.5 s step: in
    the air mass (wind-aware) its air speed becomes 2.3 m/s; over the ground the bridge caps the ground speed at
    the 2.5 m/s air-speed limit, so the push of the wind is given away."""
    cfg = CFG.replace(accel_max_m_s2=10.0, heading_rate_max_rad_s=10.0)
    world = _world(1)
    world = world.replace(speed_m_s=np.full(world.speed_m_s.shape, 1.8), heading_rad=np.zeros(world.heading_rad.shape))
    for accel, air_east, ground in [(0.0, 1.8, (1.8, 1.0)),
                                    (1.0, 2.3 if wind_aware else None,
                                     (2.3, 1.0) if wind_aware else tuple(2.5 * np.array([1.8, 1.0]) / np.hypot(1.8, 1)))]:
        sky = _sky(AirRanges.fixed(wind_m_s=1.0, wind_aware=wind_aware), world)
        sky.wind_m_s[:] = sky.wind_estimate_m_s[:] = (0.0, 1.0)   # a 1 m/s crosswind from the south
        seen = sky.perceive(world, cfg)
        actions = np.zeros(world.pos_m.shape)
        actions[..., 0] = accel
        after, _ = step(world, sky.command(world, seen, actions, cfg), cfg)
        here = after.alive[0, :-1]                                # the pursuers of this episode
        flown = _ground_velocity(after)[0, :-1][here] + sky.wind_now()[0]
        np.testing.assert_allclose(flown, np.broadcast_to(ground, flown.shape), atol=1e-9)
        if air_east is not None:
            np.testing.assert_allclose(after.speed_m_s[0, :-1][here], air_east, atol=1e-9)


def test_latency_of_one_step_shows_the_state_one_step_old():
    world = _world()
    sky = _sky(AirRanges.fixed(latency_s=CFG.dt_s), world)
    sky.perceive(world, CFG)
    after, _ = step(world, np.zeros(world.pos_m.shape), CFG)
    after = sky.drift(world, after, CFG)
    seen = sky.perceive(after, CFG)
    np.testing.assert_allclose(seen.pos_m, world.pos_m, atol=1e-12)


def test_a_lost_message_leaves_the_last_one_seen():
    world = _world(8)
    sky = _sky(AirRanges.fixed(loss=0.5), world)
    first = sky.perceive(world, CFG)
    after, _ = step(world, np.zeros(world.pos_m.shape), CFG)
    after = sky.drift(world, after, CFG)
    seen = sky.perceive(after, CFG)
    stale = np.all(seen.pos_m == first.pos_m, axis=-1)
    moved = after.alive & (np.linalg.norm(after.pos_m - world.pos_m, axis=-1) > 0)
    assert 0.2 < stale[moved].mean() < 0.8                    # about half the messages lost
    np.testing.assert_array_equal(seen.pos_m[moved & ~stale], after.pos_m[moved & ~stale])


def test_an_episode_flies_the_same_in_any_batch():
    ranges = AirRanges(wind_m_s=(0.0, 2.0), gust_m_s=(0.0, 0.5), gps_noise_m=(0.0, 1.0), latency_s=(0.0, 0.3),
                       loss=(0.0, 0.1))
    cfg = CFG.replace(time_limit_s=60.0)
    whole = run_episodes(cfg, hunting.pursuers, scripted.evader, 6, 11, air=ranges)
    parts = [run_episodes(cfg, hunting.pursuers, scripted.evader, 2, 11, first=f, air=ranges) for f in (0, 2, 4)]
    for key in whole:
        np.testing.assert_array_equal(whole[key], np.concatenate([p[key] for p in parts]))
    clean = run_episodes(cfg, hunting.pursuers, scripted.evader, 6, 11)
    assert not all(np.array_equal(whole[k], clean[k]) for k in ("outcome", "steps", "lost"))


def test_ranges_are_checked_and_read_from_a_table():
    with pytest.raises(ValueError, match="loss"):
        AirRanges(loss=(0.0, 1.0))
    with pytest.raises(ValueError, match="wind_m_s"):
        AirRanges(wind_m_s=(2.0, 1.0))
    with pytest.raises(ValueError, match="unknown"):
        AirRanges.from_dict({"wnd_m_s": 1.0})
    ranges = AirRanges.from_dict({"wind_m_s": [0, 2], "loss": 0.1})
    assert ranges.wind_m_s == (0.0, 2.0) and ranges.loss == (0.1, 0.1) and ranges.active
    assert AirRanges.from_dict(ranges.to_dict()) == ranges
    assert not AirRanges().active
    with pytest.raises(ValueError, match="one step"):
        AirRanges.fixed(latency_s=0.6).check(CFG)

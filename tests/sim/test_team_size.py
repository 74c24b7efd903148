"""A fixed team size is a scenario concern: n_pursuers_min = n_pursuers_max (ScenarioConfig.with_team_size), flown
in the world arrays of the scenario it was cut from (pursuer_slots)."""

import dataclasses
import hashlib
import tomllib

import numpy as np
import pytest

from sim.config import ConfigError, ScenarioConfig
from sim.evaluate import episode_worlds
from sim.scenario import sample_worlds


def _digest(world) -> str:
    """The world's bytes, floats rounded to 1e-9 (m, m/s, rad): numpy's float64 trigonometry differs in the last bit
    between CPUs (SIMD code with AVX-512, the C library without)."""
    h = hashlib.sha256()
    for f in dataclasses.fields(world):
        a = np.ascontiguousarray(getattr(world, f.name))
        h.update((np.round(a, 9) + 0.0 if a.dtype.kind == "f" else a).tobytes())
    return h.hexdigest()[:16]


# episode_worlds(ScenarioConfig(), 1000, 0, 20, n) before the team size moved into the scenario (7addfb3); the exact
# digests of that code (held until 2026-12-25, AVX-512 machines) rounded as above
BEFORE = {1: "910743b509b90023", 4: "e3715e7477068a03", 6: "2ed8ebeb0cad1fda"}


@pytest.mark.parametrize("n", sorted(BEFORE))
def test_a_fixed_team_draws_the_worlds_the_separate_argument_drew(n):
    assert _digest(episode_worlds(ScenarioConfig().with_team_size(n), 1000, 0, 20)) == BEFORE[n]


def test_with_team_size_sets_both_bounds_and_keeps_the_slots():
    cfg = ScenarioConfig().with_team_size(4)
    assert (cfg.n_pursuers_min, cfg.n_pursuers_max, cfg.fixed_team_size) == (4, 4, 4)
    assert cfg.n_pursuer_slots == 6 and cfg.pursuer_slots == 6
    assert ScenarioConfig().fixed_team_size is None
    wide = ScenarioConfig().with_team_size(9)                     # more than the slots: the slots grow
    assert (wide.n_pursuers_max, wide.n_pursuer_slots, wide.pursuer_slots) == (9, 9, None)
    assert ScenarioConfig().with_team_size(6).pursuer_slots is None   # equal to n_pursuers_max: one spelling


@pytest.mark.parametrize("n", [1, 3, 5])
def test_min_equal_max_gives_that_team_in_every_episode(n):
    cfg = ScenarioConfig().with_team_size(n)
    world = sample_worlds(cfg, np.random.default_rng(4), 200)
    assert (world.present[:, :-1].sum(axis=1) == n).all()
    assert world.pos_m.shape == (200, 7, 2)                       # the default scenario's 6 slots + the enemy
    plain = ScenarioConfig(n_pursuers_min=n, n_pursuers_max=n)    # the same team in its own, narrower arrays
    assert (sample_worlds(plain, np.random.default_rng(4), 50).present[:, :-1].sum(axis=1) == n).all()


def test_the_slots_round_trip_and_stay_out_of_a_plain_scenario():
    assert "pursuer_slots" not in ScenarioConfig().to_dict()
    assert "pursuer_slots =" not in ScenarioConfig().to_toml()
    cfg = ScenarioConfig().with_team_size(4)
    assert cfg.to_dict()["pursuer_slots"] == 6
    assert ScenarioConfig.from_dict(cfg.to_dict()) == cfg
    assert ScenarioConfig.from_dict(tomllib.loads(cfg.to_toml())) == cfg
    assert ScenarioConfig.from_dict(dataclasses.asdict(ScenarioConfig())) == ScenarioConfig()


@pytest.mark.parametrize("changes, message", [
    ({"pursuer_slots": 3}, "pursuer_slots = 3 must be at least n_pursuers_max = 6"),
    ({"pursuer_slots": 2.5}, "pursuer_slots = 2.5: expected a whole number"),
    ({"pursuer_slots": 40}, r"pursuer_slots = 40: allowed range is \[1, 16\]"),
])
def test_bad_slots_are_refused_by_name(changes, message):
    with pytest.raises(ConfigError, match=message):
        ScenarioConfig(**changes)


def test_a_team_above_the_field_range_names_the_field():
    with pytest.raises(ConfigError, match=r"team size 17: n_pursuers_min = 17: allowed range is \[1, 16\]"):
        ScenarioConfig().with_team_size(17)

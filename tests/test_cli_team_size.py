"""--n-pursuers is a scenario value: N sets n_pursuers_min = n_pursuers_max = N (in the scenario's own slots), and
`swarm sitl` serves a fixed team of 3 unless told otherwise, said where its flag is defined."""

import pytest

from sim.config import ScenarioConfig
from swarm.cli import build_parser
from swarm.commands.sitl import _scenario
from swarm.common import scenario_from_args
from swarm.errors import UserError


def _args(*argv):
    return build_parser().parse_args(list(argv))


def test_n_pursuers_sets_both_bounds_of_the_scenario():
    cfg = scenario_from_args(_args("eval", "--n-pursuers", "4"))
    assert (cfg.n_pursuers_min, cfg.n_pursuers_max, cfg.n_pursuer_slots) == (4, 4, 6)
    assert scenario_from_args(_args("eval")) == ScenarioConfig()          # no flag: the scenario's range


def test_n_pursuers_above_the_scenario_is_refused_in_one_line():
    with pytest.raises(UserError, match=r"--n-pursuers 9: must be an integer in 1\.\.6 \(the scenario's "
                                        r"n_pursuers_max\)"):
        scenario_from_args(_args("eval", "--n-pursuers", "9"))
    with pytest.raises(UserError, match=r"--n-pursuers 4: must be an integer in 1\.\.3"):
        scenario_from_args(_args("demo", "--scenario", "scenarios/three_defenders.toml", "--n-pursuers", "4"))


def test_swarm_sitl_serves_three_by_default_and_raises_the_slots_for_more():
    cfg = _scenario(_args("sitl"))
    assert (cfg.n_pursuers_min, cfg.n_pursuers_max, cfg.n_pursuer_slots) == (3, 3, 6)
    wide = _scenario(_args("sitl", "--n-pursuers", "9"))
    assert (wide.n_pursuers_min, wide.n_pursuers_max, wide.n_pursuer_slots) == (9, 9, 9)


def test_start_sitl_needs_a_fixed_team_or_worlds():
    from swarm.commands.fly import start_sitl

    with pytest.raises(ValueError, match="fixed team size"):
        start_sitl(ScenarioConfig(), 0, None, lockstep=True)

"""The reference enemies of `policies.enemies` (the planning and the feinting attacker), the suite they belong to, and
`swarm eval --evader suite`."""

from __future__ import annotations

import json

import numpy as np
import pytest

from policies import hunting, scripted
from policies.enemies import feint, planning
from policies.enemies.feint import FeintingAttacker
from policies.enemies.memory import EpisodeMemory, episode_keys
from policies.enemies.planning import PlanningAttacker
from policies.enemies.suite import SUITE, fly_suite, member_names, most_breached, summarise_suite, worst_case
from policies.loader import PolicySpecError, load_policy, spec_name
from sim.config import ScenarioConfig
from sim.evaluate import episode_worlds, run_episodes, summarise
from sim.frames import wrap_pi
from sim.policy import combine
from sim.step import step
from sim.world import Outcome, build_world

ATTACKERS = (PlanningAttacker, FeintingAttacker)
SHORT = ScenarioConfig(time_limit_s=45.0, speed_ratio=4.0)     # short episodes: the learned members time out


def _fly(world, cfg, pursuers, enemy, steps=None):
    n = 0
    while not world.done.all() and (steps is None or n < steps):
        world, _ = step(world, combine(world.read_only(), cfg, pursuers, enemy), cfg)
        n += 1
    return world


# --- limits and safety --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("attacker", ATTACKERS)
@pytest.mark.parametrize("ratio", [1.4, 4.0])
def test_each_attacker_obeys_the_action_limits(attacker, ratio):
    cfg = ScenarioConfig(speed_ratio=ratio)
    world, enemy = episode_worlds(cfg, 3000, 0, 12), attacker()
    seen = 0
    for _ in range(120):
        view = world.read_only()
        a = enemy(view, cfg)
        assert a.shape == (12, cfg.n_pursuers_max + 1, 2) and np.isfinite(a).all()
        row = a[~view.done, -1]
        assert (np.abs(row[:, 0]) <= cfg.accel_max_m_s2 + 1e-12).all()
        assert (np.abs(row[:, 1]) <= cfg.heading_rate_max_rad_s + 1e-12).all()
        seen += len(row)
        actions = hunting.pursuers(view, cfg)
        actions[:, -1] = a[:, -1]
        world, _ = step(world, actions, cfg)
        if world.done.all():
            break
    assert seen > 500


@pytest.mark.parametrize("attacker", ATTACKERS)
@pytest.mark.parametrize("ratio", [1.4, 4.0])
def test_alone_each_attacker_reaches_the_pa_without_losing_itself(attacker, ratio):
    cfg = ScenarioConfig(speed_ratio=ratio)
    world = episode_worlds(cfg, 20, 0, 40)
    alive = world.alive.copy()
    alive[:, :-1] = False                      # no pursuers: only the NFZs and the edge stand in the way
    world = _fly(world.replace(alive=alive), cfg, scripted.pursuers, attacker())
    assert (world.outcome == Outcome.EVADER_LOST).sum() == 0
    assert (world.outcome == Outcome.BREACHED).mean() >= 0.98


# --- determinism --------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("attacker", ATTACKERS)
def test_each_attacker_is_deterministic_per_seed(attacker):
    cfg = ScenarioConfig(speed_ratio=3.0)
    enemy = attacker()
    a = run_episodes(cfg, hunting.pursuers, enemy, 6, 3000, batch_size=6)
    again = run_episodes(cfg, hunting.pursuers, enemy, 6, 3000, batch_size=4)    # reused, other batches
    fresh = run_episodes(cfg, hunting.pursuers, attacker(), 6, 3000)
    other = run_episodes(cfg, hunting.pursuers, attacker(), 6, 3001)
    for k in ("outcome", "steps", "lost"):
        np.testing.assert_array_equal(a[k], again[k])
        np.testing.assert_array_equal(a[k], fresh[k])
    assert not np.array_equal(a["steps"], other["steps"])


def test_asking_twice_at_one_step_gives_the_same_action():
    cfg = ScenarioConfig(speed_ratio=2.0)
    world, enemy = episode_worlds(cfg, 3000, 0, 4), PlanningAttacker()
    for _ in range(30):                          # a plan to carry on
        view = world.read_only()
        first = enemy(view, cfg)
        np.testing.assert_array_equal(first, enemy(view, cfg))
        world, _ = step(world, combine(view, cfg, scripted.pursuers, lambda w, c: first), cfg)


def test_episode_keys_tell_episodes_apart_and_ignore_the_batch_order():
    cfg = ScenarioConfig()
    world = episode_worlds(cfg, 5, 0, 6)
    keys = episode_keys(world)
    assert len(set(keys.tolist())) == 6
    np.testing.assert_array_equal(episode_keys(world.index(np.array([3, 1]))), keys[[3, 1]])
    twice = episode_keys(world.index(np.array([2, 2])))          # the same world twice: one key each
    assert twice[0] != twice[1]
    memory = EpisodeMemory(np.array([7.0]))
    k, values, fresh = memory.recall(world)
    assert fresh.all() and (values == 7.0).all()
    memory.store(k, world.step, values, values + 1)
    later = world.replace(step=world.step + 1)
    _, values, fresh = memory.recall(later.index(np.array([4, 0])))
    assert not fresh.any() and (values == 8.0).all()
    _, _, fresh = memory.recall(world.replace(step=world.step + 5))      # a gap: a new start
    assert fresh.all()


# --- the planning attacker prefers an uncovered approach ----------------------------------------------------------

def _two_pursuers(cfg, covered_side: float):
    """PA at the centre, the enemy 110 m south of it heading north; two pursuers hold the PA edge on the east
    (covered_side = +1) or the west (-1) side of the enemy's straight line in, at their minimum speed."""
    pa = np.array([250.0, 250.0])
    guards = pa + np.array([[covered_side * 38.0, -22.0], [covered_side * 38.0, 8.0]])
    return build_world(cfg, guards, cfg.pursuer_speed_min_m_s, np.pi / 2, pa + [0.0, -110.0],
                       cfg.evader_speed_max_m_s, np.pi / 2, pa)


@pytest.mark.parametrize("covered_side", [1.0, -1.0])
def test_the_planner_prefers_the_uncovered_approach(covered_side):
    cfg = ScenarioConfig(speed_ratio=2.0, n_nfz=0)
    world = _two_pursuers(cfg, covered_side).read_only()
    choice = planning.choose(world, cfg, planning.PLAN_DEFAULT[None], np.ones(1, bool))
    entry_east = np.cos(choice["entry_rad"][0])
    assert np.sign(entry_east) == -covered_side and abs(entry_east) > 0.3      # the far side's edge
    # and it turns that way at once: west of north is counter-clockwise (positive rate)
    rate = PlanningAttacker()(world, cfg)[0, -1, 1]
    assert np.sign(rate) == covered_side and abs(rate) > 0.1


def test_the_planner_commits_to_its_approach():
    cfg = ScenarioConfig(speed_ratio=2.0, n_nfz=0)
    world = _two_pursuers(cfg, 1.0)
    enemy = PlanningAttacker()
    entries, kept = [], []
    for _ in range(20):
        view = world.read_only()
        keys, plan, fresh = enemy.memory.recall(view)
        choice = planning.choose(view, cfg, plan, fresh)
        entries.append(int(choice["entry"][0]))
        kept.append(bool(choice["kept"][0]))
        hold = np.zeros((1, world.n_agents, 2))
        hold[:, :-1, 1] = cfg.heading_rate_max_rad_s                  # the guards circle on the spot (2 m radius)
        hold[:, -1] = enemy(view, cfg)[:, -1]
        world, _ = step(world, hold, cfg)
    assert not kept[0] and sum(kept[1:]) >= 15
    assert len(set(entries[5:])) <= 2


# --- the feinting attacker ----------------------------------------------------------------------------------------

def test_the_feint_switches_to_the_far_side_once_its_side_is_covered():
    cfg = ScenarioConfig(speed_ratio=2.0, n_nfz=0)
    pa = np.array([250.0, 250.0])
    far = pa + np.array([[-60.0, 150.0], [-80.0, 160.0], [-40.0, 170.0]])   # north-west, far from the enemy
    world = build_world(cfg, far, 1.0, 0.0, pa + [80.0, 0.0], 4.0, np.pi, pa)  # enemy 50 m out, east of the PA
    enemy = FeintingAttacker()
    _, info = enemy.decide(world.read_only(), cfg)
    side = info["side_rad"][0]
    assert abs(wrap_pi(side - 0.0)) <= feint.SIDE_OFFSET_RAD + 1e-9
    assert not info["switched"][0]
    assert abs(wrap_pi(info["entry_rad"][0] - side)) <= feint.THREAT_HALF_RAD + 1e-9     # it threatens its side
    # next step a pursuer has come to cover that side's entry point: it switches, to the far half
    pos = world.pos_m.copy()
    pos[0, 0] = pa + 36.0 * np.array([np.cos(side), np.sin(side)])
    heading = world.heading_rad.copy()
    heading[0, 0] = side + np.pi
    covered = world.replace(pos_m=pos, heading_rad=heading, step=world.step + 1)
    assert feint.covered(covered.read_only(), cfg, np.array([side]))[0]
    _, info = enemy.decide(covered.read_only(), cfg)
    assert info["switched"][0] and info["side_rad"][0] == side
    assert abs(wrap_pi(info["entry_rad"][0] - side)) >= feint.STRIKE_OFF_RAD - 1e-9
    # for good: the pursuer gone again, it still attacks the far side
    _, info = enemy.decide(world.replace(step=world.step + 2).read_only(), cfg)
    assert info["switched"][0] and abs(wrap_pi(info["entry_rad"][0] - side)) >= feint.STRIKE_OFF_RAD - 1e-9


def test_in_flight_the_feint_switches_side_and_attacks_there():
    cfg = ScenarioConfig(speed_ratio=2.0)
    world, enemy = episode_worlds(cfg, 3000, 0, 10), FeintingAttacker()
    first_side = None
    switched_at = np.full(10, -1)
    latest_s = feint.SWITCH_MIN_S + feint.SWITCH_SPREAD_S
    for n in range(int(latest_s / cfg.dt_s) + 1):
        view = world.read_only()
        a, info = enemy.decide(view, cfg)
        if first_side is None:
            first_side = info["side_rad"]
        np.testing.assert_array_equal(info["side_rad"], first_side)          # one feint side per episode
        off = np.abs(wrap_pi(info["entry_rad"] - first_side))
        running = ~view.done
        assert (off[running & ~info["switched"]] <= feint.THREAT_HALF_RAD + 1e-9).all()
        assert (off[running & info["switched"]] >= feint.STRIKE_OFF_RAD - 1e-9).all()
        switched_at[(switched_at < 0) & info["switched"] & running] = n
        actions = scripted.pursuers(view, cfg)
        actions[:, -1] = a[:, -1]
        world, _ = step(world, actions, cfg)
    assert (switched_at >= 0).sum() >= 8                  # every episode still running by then (most) switched
    _, switch_s = feint.draws(episode_keys(episode_worlds(cfg, 3000, 0, 10)))
    early = (switched_at >= 0) & (switched_at * cfg.dt_s < switch_s - 1.0)
    assert early.sum() >= 3                              # some before their time: the ring came to cover the side


# --- specs --------------------------------------------------------------------------------------------------------

def test_the_loader_accepts_the_enemies_and_refuses_them_for_the_pursuit():
    cfg = ScenarioConfig()
    world = episode_worlds(cfg, 5, 0, 3).read_only()
    for spec in ("planning", "feinting", "planning+safety"):
        enemy = load_policy(spec, cfg, "evader")
        assert enemy(world, cfg).shape == (3, cfg.n_pursuers_max + 1, 2)
        with pytest.raises(PolicySpecError, match="enemy"):
            load_policy(spec.removesuffix("+safety"), cfg, "pursuers")
    assert load_policy("planning", cfg, "evader") is not load_policy("planning", cfg, "evader")   # own memory
    for side in ("evader", "pursuers"):
        with pytest.raises(PolicySpecError, match="suite"):
            load_policy("suite", cfg, side)
    assert [spec_name(s) for s in SUITE] == member_names() == [
        "scripted", "planning", "feinting", "cotrained_evader+safety", "cotrained_safe_evader"]
    for spec in SUITE:                                   # every member loads as an enemy
        assert callable(load_policy(spec, cfg, "evader"))


# --- the suite ----------------------------------------------------------------------------------------------------

def test_the_suite_is_deterministic_per_seed():
    def figures(seed, batch, specs=SUITE):
        flown = fly_suite(SHORT, scripted.pursuers, 6, seed, batch_size=batch, specs=specs)
        suite = summarise_suite(SHORT, flown, seed)
        return {k: (r.success.count, r.breach.count, r.timeout.count, r.evader_lost.count, r.mean_pursuers_lost,
                    tuple(flown[k]["steps"])) for k, r in suite["members"].items()}

    a = figures(1000, 6)
    assert list(a) == member_names()
    assert figures(1000, 4) == a                          # the same episodes whatever the batches
    attackers = SUITE[:3]                                 # another seed, other episodes (the quick members)
    b = figures(1001, 6, attackers)
    assert b != {k: a[k] for k in member_names(attackers)}
    assert b["planning"][-1] != a["planning"][-1]


def test_the_worst_case_is_the_member_captured_least():
    cfg = ScenarioConfig()

    def report(outcomes):
        o = np.array(outcomes, np.int8)
        return summarise(cfg, {"outcome": o, "steps": np.full(len(o), 100), "n_pursuers": np.full(len(o), 4),
                               "lost": np.zeros(len(o), int)}, 0)

    c, b, t = Outcome.CAPTURED, Outcome.BREACHED, Outcome.TIMEOUT
    reports = {"a": report([c, c, c, b]), "b": report([c, t, t, t]), "c": report([c, b, b, b]), "d": report([c] * 4)}
    assert worst_case(reports) == "c"                      # 25% capture, and the more breaches of the two at 25%
    assert worst_case({k: reports[k] for k in ("a", "b", "d")}) == "b"
    # the PA's worst case: the most breaches; "e" ties "c" on breaches and captures less, so it is the worse
    reports["e"] = report([t, b, b, b])
    assert most_breached(reports) == "e"
    assert most_breached({k: reports[k] for k in ("a", "b", "d")}) == "a"
    assert most_breached({k: reports[k] for k in ("b", "d")}) == "b"     # no breach anywhere: the fewest captures


def _scenario(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(f"time_limit_s = {SHORT.time_limit_s}\n")
    return str(path)


def test_swarm_eval_suite_prints_a_row_per_member_and_the_worst_case(tmp_path, capsys):
    from swarm.cli import main

    assert main(["eval", "--pursuers", "scripted", "--evader", "suite", "--episodes", "6", "--speed-ratio", "4",
                 "--scenario", _scenario(tmp_path), "--no-log"]) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.strip().split(" ")[0] in member_names()]
    assert [r.split()[0] for r in rows] == member_names()
    assert all("/6)" in r for r in rows)
    worst = [line for line in out.splitlines() if "WORST CASE" in line]
    assert len(worst) == 1 and worst[0].split("WORST CASE: ")[1].split(":")[0] in member_names()
    breached = [line for line in out.splitlines() if "MOST BREACHED" in line]
    assert len(breached) == 1 and breached[0].split("MOST BREACHED: ")[1].split(":")[0] in member_names()


def test_swarm_eval_suite_json_names_the_worst_and_pairs_each_member(tmp_path, capsys):
    from swarm.cli import main

    assert main(["eval", "--pursuers", "hunting", "--evader", "suite", "--episodes", "6", "--speed-ratio", "4",
                 "--scenario", _scenario(tmp_path), "--paired-with", "scripted", "--json", "--no-log"]) == 0
    body = json.loads(capsys.readouterr().out)
    assert body["suite"] == member_names() == list(body["members"])
    rates = {k: m["success"]["rate"] for k, m in body["members"].items()}
    assert body["worst"] in rates and rates[body["worst"]] == min(rates.values())
    assert body["worst_success"] == body["members"][body["worst"]]["success"]
    breaches = {k: m["breach"]["rate"] for k, m in body["members"].items()}
    assert breaches[body["most_breached"]] == max(breaches.values())
    for m in body["members"].values():
        p = m["paired"]
        assert p["baseline"] == "scripted" and m["episodes"] == 6
        assert sum(p[k] for k in ("both", "only_pursuers", "only_baseline", "neither")) == 6
        assert p["both"] + p["only_pursuers"] == m["success"]["count"]

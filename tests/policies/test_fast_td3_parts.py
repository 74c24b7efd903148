"""The FastTD3 learner's parts: n-step targets, the C51 projection, the normaliser, the curriculum rule, the n-step
replay, a critic that fits a fixed batch, and a few seconds of the whole run into a checkpoint `swarm eval` loads."""

import numpy as np
import pytest
import torch

from policies.curriculum import Curriculum, Stage, ratio_ladder
from policies.distributional import expected_value, project, support
from policies.fast_td3 import FastTD3, FastTD3Config, critic_rows, train
from policies.networks import Actor
from policies.normalize import RunningNormalizer, fold_into_actor
from policies.nstep import nstep_returns, nstep_targets
from policies.nstep_replay import NStepReplay
from sim.config import ScenarioConfig


@pytest.fixture(autouse=True)
def _one_thread():
    """One torch thread, as the learner runs (two threads on the shared cores were 25x slower here)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


# -- n-step returns --------------------------------------------------------------------------------------------------

R = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
V = np.array([10.0, 20.0, 30.0, 40.0, 50.0])        # V[t]: value of the state after step t


def _one(terminated=(), truncated=(), n=3, gamma=0.5):
    term, trunc = np.zeros((5, 1), bool), np.zeros((5, 1), bool)
    term[list(terminated), 0] = True
    trunc[list(truncated), 0] = True
    return nstep_returns(R[:, None], term, trunc, V[:, None], gamma, n)[:, 0]


def test_nstep_without_episode_end():
    # gamma 0.5, n 3:
    # G0 = 1 + .5*2 + .25*3 + .125*V2(30) = 1 + 1 + .75 + 3.75 = 6.5
    # G1 = 2 + .5*3 + .25*4 + .125*V3(40) = 2 + 1.5 + 1 + 5    = 9.5
    # G2 = 3 + .5*4 + .25*5 + .125*V4(50) = 3 + 2 + 1.25 + 6.25 = 12.5
    # G3 = 4 + .5*5 + .25*V4(50)  (the arrays end: m = 2)      = 4 + 2.5 + 12.5 = 19
    # G4 = 5 + .5*V4(50)                                        = 30
    np.testing.assert_allclose(_one(), [6.5, 9.5, 12.5, 19.0, 30.0])


def test_nstep_terminal_stops_sum_and_bootstrap():
    # terminal at step 1: G0 = 1 + .5*2 = 2 (no bootstrap); G1 = 2; from step 2 a new episode:
    # G2 = 12.5, G3 = 19, G4 = 30 as above
    np.testing.assert_allclose(_one(terminated=[1]), [2.0, 2.0, 12.5, 19.0, 30.0])


def test_nstep_truncation_bootstraps_from_the_last_state():
    # time limit at step 1: G0 = 1 + .5*2 + .25*V1(20) = 1 + 1 + 5 = 7; G1 = 2 + .5*V1(20) = 12
    np.testing.assert_allclose(_one(truncated=[1]), [7.0, 12.0, 12.5, 19.0, 30.0])


def test_nstep_terminal_wins_over_truncation_and_n1_is_td0():
    # terminal and time limit at once at step 0: G0 = r0 = 1 (terminal)
    assert _one(terminated=[0], truncated=[0])[0] == 1.0
    # n = 1, gamma .5: G_t = r_t + .5 V_t
    np.testing.assert_allclose(_one(n=1), R + 0.5 * V)


def test_nstep_targets_parts_and_independent_streams():
    rewards = np.stack([R, R], axis=1)
    term = np.zeros((5, 2), bool)
    term[1, 1] = True
    ret, discount, index = nstep_targets(rewards, term, np.zeros((5, 2), bool), 0.5, 3)
    # stream 0, row 0: sum 1 + 1 + .75 = 2.75, discount .5^3 = .125 on the state after step 2
    assert (ret[0, 0], discount[0, 0], index[0, 0]) == (2.75, 0.125, 2)
    # stream 1, row 0: cut by the terminal at step 1: sum 2, discount 0
    assert (ret[0, 1], discount[0, 1], index[0, 1]) == (2.0, 0.0, 1)
    with pytest.raises(ValueError):
        nstep_targets(rewards, term, term, 0.5, 0)


# -- categorical projection ----------------------------------------------------------------------------------------

Z = support(0.0, 4.0, 5)                               # atoms 0, 1, 2, 3, 4 (spacing 1)


def _proj(probs, reward, discount):
    return project(torch.tensor([probs], dtype=torch.float32), torch.tensor([reward]), torch.tensor([discount]), Z)[0]


def test_projection_splits_mass_between_neighbours():
    # all mass on z = 2; 0.5 + 0.5 * 2 = 1.5: half to atom 1, half to atom 2
    np.testing.assert_allclose(_proj([0, 0, 1, 0, 0], 0.5, 0.5), [0, 0.5, 0.5, 0, 0], atol=1e-6)
    # half on z = 1, half on z = 2; reward .25, discount 1: 1 -> 1.25 (.75 to atom 1, .25 to atom 2),
    # 2 -> 2.25 (.75 to atom 2, .25 to atom 3); times .5: [0, .375, .125 + .375, .125, 0]
    p = _proj([0, 0.5, 0.5, 0, 0], 0.25, 1.0)
    np.testing.assert_allclose(p, [0, 0.375, 0.5, 0.125, 0], atol=1e-6)
    assert float(p.sum()) == pytest.approx(1.0)
    # expected value 1.75 = .5 * 1.25 + .5 * 2.25
    assert float(expected_value(p, Z)) == pytest.approx(1.75)


def test_terminal_target_collapses_onto_the_reward():
    uniform = [0.2] * 5
    # discount 0: every atom moves to r = 3, exactly an atom (l == u): all mass there
    np.testing.assert_allclose(_proj(uniform, 3.0, 0.0), [0, 0, 0, 1, 0], atol=1e-6)
    # r = 2.7 between atoms 2 and 3: .3 to atom 2, .7 to atom 3
    np.testing.assert_allclose(_proj(uniform, 2.7, 0.0), [0, 0, 0.3, 0.7, 0], atol=1e-6)
    # clipped to the support at both ends (and l == u there too)
    np.testing.assert_allclose(_proj(uniform, 10.0, 0.9), [0, 0, 0, 0, 1], atol=1e-6)
    np.testing.assert_allclose(_proj(uniform, -5.0, 0.0), [1, 0, 0, 0, 0], atol=1e-6)


def test_projection_keeps_the_clipped_expected_target():
    g = torch.Generator().manual_seed(3)
    z = support(-10.0, 10.0, 51)
    probs = torch.softmax(torch.randn(256, 51, generator=g) * 2, -1)
    reward = torch.randn(256, generator=g) * 4
    discount = torch.rand(256, generator=g)
    discount[:32] = 0.0
    out = project(probs, reward, discount, z)
    np.testing.assert_allclose(out.sum(-1), 1.0, atol=1e-5)
    assert (out >= 0).all()
    clipped = (reward[:, None] + discount[:, None] * z).clamp(-10.0, 10.0)
    np.testing.assert_allclose(expected_value(out, z), (probs * clipped).sum(-1), atol=1e-4)


# -- observation normaliser ----------------------------------------------------------------------------------------

def test_normaliser_matches_numpy_over_batches():
    rng = np.random.default_rng(0)
    batches = [rng.normal(3.0, 2.0, (k, 4)) * [1, 10, 0.1, 1] + [0, 1e6, -5, 0] for k in (1, 7, 100, 3, 250)]
    norm = RunningNormalizer(4)
    for b in batches:
        norm.update(b.astype(np.float32))
    every = np.concatenate([b.astype(np.float32) for b in batches]).astype(np.float64)
    assert norm.count == len(every)
    np.testing.assert_allclose(norm.mean, every.mean(0), rtol=1e-12)
    np.testing.assert_allclose(norm.var, every.var(0), rtol=1e-9)
    x = torch.from_numpy(every[:5])
    np.testing.assert_allclose(norm(x), (every[:5] - every.mean(0)) / np.sqrt(every.var(0) + norm.eps), rtol=1e-9)


def test_normaliser_state_round_trip_and_fold_into_actor():
    rng = np.random.default_rng(1)
    norm = RunningNormalizer(26)
    norm.update(rng.normal(0.5, 0.3, (500, 26)) * rng.uniform(0.01, 2, 26))
    copy = RunningNormalizer(26)
    copy.load_state_dict(norm.state_dict())
    np.testing.assert_array_equal(copy.mean, norm.mean)
    np.testing.assert_array_equal(copy.var, norm.var)
    actor = Actor(26, 2, torch.Generator().manual_seed(0))
    obs = torch.from_numpy(rng.normal(0.5, 0.3, (64, 26)).astype(np.float32))
    folded = fold_into_actor(actor, norm)
    with torch.no_grad():
        np.testing.assert_allclose(folded(obs), actor(norm(obs)), atol=1e-5)


# -- curriculum ----------------------------------------------------------------------------------------------------

def test_curriculum_moves_on_after_patience_passes_in_a_row():
    stages = ratio_ladder(1.0, 1.4, 0.2, direct_shares=(0.5,))
    assert stages == (Stage(1.0, 0.5), Stage(1.0), Stage(1.2), Stage(1.4))
    cur = Curriculum(stages, threshold=0.5, patience=2)
    assert not cur.record(0.6)            # one pass of two
    assert not cur.record(0.4)            # below: the count restarts
    assert not cur.record(0.5)            # at the threshold counts
    assert cur.record(0.7) and cur.stage == Stage(1.0)
    for _ in range(4):
        cur.record(1.0)
    assert cur.stage == Stage(1.4) and cur.final
    assert not cur.record(1.0) and not cur.record(1.0)     # the last stage is kept
    assert ratio_ladder(1.0, 2.1, 0.5)[-1] == Stage(2.1)   # the stop ratio is always a stage


def test_direct_enemy_turns_toward_the_pa_at_full_speed():
    from policies.curriculum import direct_evader
    from sim.scenario import sample_worlds

    cfg = ScenarioConfig(speed_ratio=1.2)
    world = sample_worlds(cfg, np.random.default_rng(0), 2)
    pos = world.pos_m.copy()
    pos[:, -1] = world.pa_center_m - [[0.0, 100.0], [0.0, -100.0]]     # 100 m south, then north of the PA
    heading = world.heading_rad.copy()
    heading[:, -1] = 0.0                                                # both fly east
    world = world.replace(pos_m=pos, heading_rad=heading)
    act = direct_evader(world, cfg)[:, -1]
    assert act[0, 1] > 0 > act[1, 1]                # PA north: turn left (counter-clockwise); PA south: right
    assert (act[:, 0] >= 0).all()                   # speeding up toward 1.2 x the pursuers' top speed


# -- replay and learner --------------------------------------------------------------------------------------------

def test_nstep_replay_stores_cut_targets_with_their_bootstrap_state():
    buf = NStepReplay(16, obs_dim=1, action_dim=1, n=2, gamma=0.5)
    # stream 0: rewards 1, 2, 3, no end; stream 1: not acting at step 0, terminal at step 1
    valid = [np.array([True, False]), np.array([True, True]), np.array([True, True])]
    term = [np.array([False, False]), np.array([False, True]), np.array([False, False])]
    for t in range(3):
        buf.add_step(np.array([[t], [10 + t]], np.float32), np.zeros((2, 1), np.float32),
                     np.array([t + 1.0, 5.0]), term[t], np.zeros(2, bool),
                     np.array([[t + 1], [11 + t]], np.float32), valid[t])
    # the first full window (steps 0-1) stores stream 0 only: G = 1 + .5*2 = 2, discount .25, boot = obs after
    # step 1 (2); the second (steps 1-2): stream 0 G = 2 + .5*3 = 3.5, discount .25, boot 3; stream 1 terminal at
    # step 1: G = 5, discount 0
    assert len(buf) == 3
    np.testing.assert_allclose(buf.ret[:3], [2.0, 3.5, 5.0])
    np.testing.assert_allclose(buf.discount[:3], [0.25, 0.25, 0.0])
    np.testing.assert_allclose(buf.boot_obs[:3, 0], [2.0, 3.0, 12.0])
    np.testing.assert_allclose(buf.obs[:3, 0], [0.0, 1.0, 11.0])


def test_critic_rows_put_own_observation_first():
    obs = np.arange(3)[None, :, None] * np.ones((1, 3, 2))             # pursuer i observes (i, i)
    rows = critic_rows(obs)
    np.testing.assert_array_equal(rows[0, 1], [1, 1, 2, 2, 0, 0])


def _tiny(**kw) -> FastTD3Config:
    base = dict(n_worlds=4, batch_size=64, critic_hidden=(32, 32), n_atoms=11, v_min=-5.0, v_max=5.0,
                replay_capacity=5000, learning_starts=200, eval_every_s=1.0, eval_episodes=2, minutes=0.05,
                lr_critic=3e-3, lr_actor=1e-3)
    return FastTD3Config(**{**base, **kw})


def test_critic_fits_a_fixed_batch():
    learner = FastTD3(_tiny(), 6, torch.Generator().manual_seed(0))
    g = torch.Generator().manual_seed(1)
    obs = torch.randn(64, 26, generator=g)
    batch = {"obs": obs, "boot_obs": obs, "action": torch.rand(64, 2, generator=g) * 2 - 1,
             "ret": obs[:, 0].clamp(-3, 3), "discount": torch.zeros(64)}   # terminal targets: a fixed distribution
    losses = [learner.update(batch)["losses/critic"] for _ in range(150)]
    assert losses[-1] < 0.5 * losses[0]


def test_same_seed_same_learner():
    from policies.fast_td3 import Run

    def actor_after(seed):
        run = Run(_tiny(seed=seed), ScenarioConfig(time_limit_s=15.0))
        for _ in range(60):
            run.collect()
            run.learn()
        assert run.learner.n_updates > 0
        return torch.nn.utils.parameters_to_vector(run.learner.actor.parameters()).detach()

    a = actor_after(0)
    assert torch.equal(a, actor_after(0))          # every generator (the critic's init too) comes from the seed
    assert not torch.equal(a, actor_after(1))


def test_enemy_thread_gives_the_same_run():
    """Planning the enemy in a background thread during the updates changes no result (also across a stale plan:
    a curriculum promotion between collects)."""
    from policies.fast_td3 import Run

    def after(threaded):
        run = Run(_tiny(enemy_thread=threaded, ratio_start=1.0, ratio_stop=1.2), ScenarioConfig(time_limit_s=15.0))
        for t in range(60):
            run.collect()
            run.learn()
            if t == 30:
                assert run.advance_curriculum(1.0)        # promote_at 0.6: the env flies ratio 1.2 from here
        return (torch.nn.utils.parameters_to_vector(run.learner.actor.parameters()).detach(), run.obs.copy(),
                run.replay.size)

    serial, threaded = after(False), after(True)
    assert torch.equal(serial[0], threaded[0])
    np.testing.assert_array_equal(serial[1], threaded[1])
    assert serial[2] == threaded[2]


def test_a_few_seconds_of_training_give_a_checkpoint_eval_loads(tmp_path):
    from policies import checkpoint as ckpt
    from sim.observe import observe
    from sim.scenario import sample_worlds

    scenario = ScenarioConfig(time_limit_s=15.0)
    record = train(_tiny(ratio_start=1.0, ratio_stop=1.2, promote_at=0.0, gamma=0.5), tmp_path, log=lambda s: None,
                   scenario=scenario)
    # promote_at 0: every evaluation passes (the record names the stage it was flown on, so after one evaluation,
    # all a loaded machine may fit in the budget, it says 1.0 and promoted)
    assert record["updates"] > 0 and (record["stage/speed_ratio"] == 1.2 or record["curriculum/promoted"])
    assert ckpt.load(tmp_path / "pursuer.pt")["meta"]["curriculum_stage"]["speed_ratio"] == 1.2
    assert np.isfinite(record["critic/mc_abs_err"])
    policy = ckpt.load_actor_policy(tmp_path / "pursuer.pt", scenario)
    world = sample_worlds(scenario, np.random.default_rng(0), 3)
    obs = observe(world, scenario)
    # (gamma .5: the MC comparison keeps steps more than 5 steps before the 30-step time limit)
    # the folded checkpoint on raw observations flies as the learner's actor on normalised ones
    payload = ckpt.load(tmp_path / "learner.pt", kind="fast_td3_learner")
    learner = FastTD3(_tiny(), 6, torch.Generator().manual_seed(0))
    learner.actor.load_state_dict(payload["actor"])
    learner.norm.load_state_dict(payload["normalizer"])
    want = learner.act(obs.reshape(-1, 26)).reshape(3, 7, 2) * ckpt.action_scale(scenario)
    np.testing.assert_allclose(policy(world, scenario), want, atol=1e-4)


def test_preact_penalty_brings_a_saturated_actor_off_its_bounds():
    def saturated_after(penalty):
        learner = FastTD3(_tiny(preact_penalty=penalty, policy_delay=1), 6, torch.Generator().manual_seed(0))
        with torch.no_grad():
            learner.actor.net[-1].bias.fill_(6.0)               # tanh(6) = 0.99999: on the bound everywhere
        g = torch.Generator().manual_seed(1)
        obs = torch.randn(64, 26, generator=g)
        batch = {"obs": obs, "boot_obs": obs, "action": torch.rand(64, 2, generator=g) * 2 - 1,
                 "ret": torch.zeros(64), "discount": torch.zeros(64)}
        shares = [learner.update(batch)["actor/saturated"] for _ in range(100)]
        return shares[0], shares[-1]

    assert saturated_after(0.0) == (1.0, 1.0)                     # the tanh gradient has vanished
    first, last = saturated_after(0.5)
    assert first == 1.0 and last == 0.0


def test_obs_goal_reaches_the_replay_and_the_checkpoint(tmp_path):
    from policies import checkpoint as ckpt
    from policies.fast_td3 import Run, save
    from policies.goals import observe_with_goals

    scenario = ScenarioConfig(time_limit_s=15.0)
    run = Run(_tiny(obs_goal="corner"), scenario)
    for _ in range(3):
        assert np.array_equal(run.obs, observe_with_goals(run.env.world, run.env.cfg, "corner"))
        run.collect()
    save(run, tmp_path, {})
    assert ckpt.load_actor_policy(tmp_path / "pursuer.pt", scenario).obs_goal == "corner"
    with pytest.raises(ValueError, match="obs_goal 'cell'"):
        Run(_tiny(obs_goal="cell"), scenario)

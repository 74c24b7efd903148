"""`swarm experiment ablation` (policies/ablation.py): the arms are the configs they say, a tiny ablation trains,
flies and tabulates every arm and baseline against the enemies on the same episodes, the worst case and the paired
steps follow from the per-episode flags, and the cache reuses what matches and re-flies what does not."""

import json

import numpy as np
import pytest

from policies.ablation import ARMS, AblationConfig, run_ablation, run_config, scenario_of
from policies.gm_td3 import GMTD3Config
from policies.ppo import PPOConfig
from sim.evaluate import run_episodes
from sim.world import Outcome

GM_TOML = """[gm]
generation_steps = 15
validation_episodes = 2
inject_every = 1
[fast]
n_worlds = 8
batch_size = 32
actor_batch_size = 32
learning_starts = 40
replay_capacity = 5000
eval_episodes = 2
critic_hidden = [16, 16]
n_step = 3
[evo]
population_size = 3
memory_capacity = 32
sensitivity_samples = 8
mmd_steps = 1
mmd_batch_size = 16
"""
PPO_TOML = """[ppo]
n_worlds = 4
rollout_steps = 15
minibatch_size = 32
epochs = 1
value_hidden = [16]
final_eval_episodes = 2
"""
SHORT = {"time_limit_s": 10.0}          # 20-step episodes


@pytest.fixture
def tiny(tmp_path) -> AblationConfig:
    (tmp_path / "gm.toml").write_text(GM_TOML)
    (tmp_path / "ppo.toml").write_text(PPO_TOML)
    return AblationConfig(arms=("ga-td3", "td3"), seeds=(0, 1), minutes=5.0, env_steps=30,
                          gm_config=str(tmp_path / "gm.toml"), ppo_config=str(tmp_path / "ppo.toml"),
                          speed_ratios=(1.4, 3.0), eval_episodes=6, enemies=("scripted", "feinting"),
                          baselines=("hunting",), scenario=SHORT, out_dir=str(tmp_path / "out"),
                          runs_dir=str(tmp_path / "runs"))


def test_each_arm_is_the_config_it_names(tiny):
    for arm in ARMS:
        cfg = run_config(tiny, arm, seed=4)
        if ARMS[arm] is None:
            assert isinstance(cfg, PPOConfig) and arm == "ippo" and cfg.seed == 4
        elif arm.endswith("+suite"):                      # the same learner on the suite-trained config
            assert isinstance(cfg, GMTD3Config) and cfg.algo + "+suite" == arm and cfg.fast.seed == 4
            suite = GMTD3Config.load(tiny.gm_suite_config)
            assert cfg.fast.strong_shares == suite.fast.strong_shares != () and cfg.validation_strong_share > 0
        else:
            assert isinstance(cfg, GMTD3Config) and cfg.algo == arm and cfg.fast.seed == 4
            assert cfg.fast.n_worlds == 8                 # the rest is the shared config's
            assert cfg.fast.strong_shares == () and cfg.validation_strong_share == 0    # the scripted enemy only
        assert cfg.max_minutes == 5.0 and cfg.env_steps == 30
    clock_only = run_config(AblationConfig(minutes=3.0), "gm-td3", seed=0)
    assert clock_only.env_steps > 10**9 and clock_only.max_minutes == 3.0    # the clock alone stops it


def test_bad_arm_or_no_budget_is_refused():
    with pytest.raises(ValueError, match="unknown arm"):
        AblationConfig(arms=("td4",))
    with pytest.raises(ValueError, match="minutes"):
        AblationConfig(minutes=0.0)


def _mtimes(root) -> dict:
    return {p.relative_to(root): p.stat().st_mtime_ns for p in sorted(root.rglob("*")) if p.is_file()
            and p.name in ("pursuer.pt", "ablation_eval.json", "hunting_eval.json")}


def test_tiny_ablation_tables_what_the_episodes_say(tiny, tmp_path):
    path = run_ablation(tiny, log=lambda s: None)
    out = tmp_path / "out"
    for name in ("ablation_worst_case.png", "ablation_members.png", "ablation_training.png"):
        assert (out / name).stat().st_size > 1000
    text = path.read_text()
    for row in ("| ga-td3 |", "| td3 |", "| hunting |", "| ga-td3 vs td3 |"):
        assert row in text
    s = json.loads((out / "ablation.json").read_text())
    assert s["members"] == ["scripted", "feinting"]

    # the baseline's flags are the episodes themselves: the same as flying them directly
    sc = scenario_of(tiny).replace(speed_ratio=3.0)
    from policies.enemies.feint import FeintingAttacker
    from policies import hunting
    direct = run_episodes(sc, hunting.pursuers, FeintingAttacker(), 6, 1000)["outcome"] == Outcome.CAPTURED
    cached = json.loads((tmp_path / "runs" / "baselines" / "hunting_eval.json").read_text())
    assert cached["flags"]["feinting"]["3.0"]["captured"] == direct.astype(int).tolist()

    flags = {arm: [json.loads((tmp_path / "runs" / f"{arm}-s{seed}" / "ablation_eval.json").read_text())["flags"]
                   for seed in (0, 1)] for arm in ("ga-td3", "td3")}
    for arm, per_seed in flags.items():
        for r in ("1.4", "3.0"):
            pooled = {m: np.concatenate([f[m][r]["captured"] for f in per_seed]) for m in s["members"]}
            assert {m: s["rates"][arm][m][r]["capture"]["count"] for m in pooled} == \
                {m: int(v.sum()) for m, v in pooled.items()}
            assert all(s["rates"][arm][m][r]["capture"]["episodes"] == 12 for m in pooled)   # 2 seeds x 6
            lowest = min(v.mean() for v in pooled.values())
            assert pooled[s["worst"][arm][r]].mean() == lowest
    for r, cell in s["paired"]["ga-td3 vs td3"].items():
        # per episode, the mean capture over the two seeds of each arm
        a = np.mean([f[cell["member"]][r]["captured"] for f in flags["ga-td3"]], axis=0)
        b = np.mean([f[cell["member"]][r]["captured"] for f in flags["td3"]], axis=0)
        assert (cell["ahead_a"], cell["ahead_b"], cell["runs_a"]) == (int((a > b).sum()), int((a < b).sum()), 2)
    assert all(s["rates"]["hunting"][m][r]["capture"]["episodes"] == 6 for m in s["members"] for r in ("1.4", "3.0"))
    assert [t["stopped_by"] for t in s["training"]["td3"]] == ["env_steps", "env_steps"]

    # a second call reuses every run and evaluation; other evaluation settings re-fly, but do not retrain
    before = _mtimes(tmp_path / "runs")
    run_ablation(tiny, log=lambda s: None)
    assert _mtimes(tmp_path / "runs") == before
    import dataclasses
    run_ablation(dataclasses.replace(tiny, eval_episodes=4), log=lambda s: None)
    after = _mtimes(tmp_path / "runs")
    assert {k: v for k, v in after.items() if k.name == "pursuer.pt"} == \
        {k: v for k, v in before.items() if k.name == "pursuer.pt"}
    assert all(after[k] != before[k] for k in before if k.name != "pursuer.pt")
    s4 = json.loads((out / "ablation.json").read_text())
    assert s4["rates"]["td3"]["scripted"]["1.4"]["capture"]["episodes"] == 8

    # a run trained again (another budget) into the same folder is flown again, not read from the old run's file
    run_ablation(dataclasses.replace(tiny, eval_episodes=4, env_steps=45), log=lambda s: None)
    again = _mtimes(tmp_path / "runs")
    assert all(again[k] != after[k] for k in after if "baselines" not in str(k))
    assert again[next(k for k in after if k.name == "hunting_eval.json")] == \
        after[next(k for k in after if k.name == "hunting_eval.json")]          # the baseline did not change


def test_a_cached_run_counts_as_trained_when_its_config_lacks_only_fields_added_since(tiny, tmp_path):
    from policies.ablation import _trained

    cfg = run_config(tiny, "gm-td3", seed=0)
    out = tmp_path / "run"
    out.mkdir()
    (out / "pursuer.pt").write_bytes(b"x")
    stored = json.loads(json.dumps(cfg.to_dict()))
    del stored["validation_strong_share"], stored["fast"]["strong_shares"]      # fields newer than the run
    (out / "config.json").write_text(json.dumps(stored))
    assert _trained(out, cfg)
    stored["fast"]["n_step"] += 1                                                 # another config: train it
    (out / "config.json").write_text(json.dumps(stored))
    assert not _trained(out, cfg)
    stored["fast"]["n_step"] -= 1
    stored["gone"] = 1                                                            # a key no config has
    (out / "config.json").write_text(json.dumps(stored))
    assert not _trained(out, cfg)

"""The ablation (`swarm experiment ablation`): TD3, GA-TD3, GM-TD3, GM-TD3 without MMD, GM-TD3 without the stable
mutation and the IPPO baseline, each trained from a random start for the same wall-clock minutes on this machine,
several seeds each, then flown held out against every member of the reference enemy suite at several speed ratios.

The arms (`ARMS`):
- the five TD3-family arms are `policies.gm_td3` runs of one config (`gm_config`, by default
  `policies/pretrained/gm_td3_scratch.toml`) that differ only in `[evo]`: `population_size = 0` is TD3, the GA with
  both switches off GA-TD3, both on GM-TD3, one off each of the two ablations;
- `ippo` is `policies.ppo` on `ppo_config` (`policies/pretrained/ippo.toml`), the same actor network;
- `td3+suite`, `ga-td3+suite`, `gm-td3+suite` (asked for by name, not in the default six): the same switches on
  `gm_suite_config` (`policies/pretrained/gm_td3_suite.toml`), which trains against the suite's planning and
  feinting attackers as well as the scripted enemy (`policies.training_enemies`), so the table says whether
  meeting the worst member in training moves the worst case.
Equal wall-clock: every run gets the same `minutes` (`max_minutes`; its env-step budget is set out of reach unless
`env_steps` says otherwise), in-training evaluation included, since that is part of what a method costs. Each
trainer checks the cap after a generation (GM family, about a minute) or an iteration (IPPO, seconds), so a run
can overshoot by that much; the table prints each run's true wall time and world steps. A run stopped by the clock
is not reproducible bit for bit (its checkpoint says `stopped_by: max_minutes`); run arms one or two at a time on
2 cores (each trainer uses one torch thread), never more, or the clock buys them less.

Evaluation: each run's saved actor and three baselines (the hand-written `hunting` and `guard` pursuits, `guard` the
strongest on the suite's worst case at ratio 1.4, and the current default `pretrained` pursuit) fly episodes
0..eval_episodes-1 of `eval_seed` (test seeds, never used by training or
selection) against every suite member at every ratio (`policies.enemies.suite.fly_suite`). Rates are pooled over
seeds (every seed flies the same episodes); a baseline is deterministic and flies them once. The worst case of a
policy at a ratio is the member it captures least often. A paired step (`PAIRS`) compares two policies on the
member that is the worst case of the pair (the lower of the two rates lowest; ties: the lower sum) with an exact
test stratified by episode (`sim.evaluate.paired_capture_over_seeds`: under the null every run of the two is
exchangeable on each episode; with one run each it is McNemar's). Pooling the runs' episodes into one McNemar test
instead would count each episode once per seed as if the seeds flew other episodes, and overstate the
significance. Runs and their evaluations are cached in `runs_dir` (a run whose
config matches and that finished is not trained again; an evaluation whose settings and checkpoint bytes match is
not flown again), so the experiment resumes where it stopped, and two invocations with disjoint `--arms` may share
one `runs_dir`.

Measured (2026-12-20, 2-core AMD EPYC, 20 min per run, 200 episodes per cell; docs/experiments/ablation_seed0/ and
docs/notebook/2026-12-20-ablation.md): every arm's worst case is the planning attacker, 4-17% at ratio 1.4 and
0-4% at 2-4. Over seeds 0-1, GA-TD3 beats GM-TD3 on it (p = 0.0096 at 1.4), and TD3 is level with GA-TD3.

Writes `ABLATION.md` (tables), `ablation.json` (every count), `ablation_worst_case.png`,
`ablation_members.png` and `ablation_training.png` into `out_dir`.
"""

from __future__ import annotations

import dataclasses
import json
import platform
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable

import numpy as np

from sim.config import ScenarioConfig
from sim.evaluate import Rate, paired_capture_over_seeds
from sim.world import Outcome
from policies.enemies.suite import SUITE, fly_suite, member_names
from logs.metadata import file_sha256
from policies.loader import PRETRAINED, PRETRAINED_DIR

# arm -> the [evo] switches of its policies.gm_td3 run; None: the IPPO baseline (policies.ppo)
SWITCHES: dict[str, dict | None] = {
    "td3": {"population_size": 0},
    "ga-td3": {"mmd": False, "stable_mutation": False},
    "gm-td3": {"mmd": True, "stable_mutation": True},
    "gm-td3-no-mmd": {"mmd": False, "stable_mutation": True},
    "gm-td3-no-stable-mutation": {"mmd": True, "stable_mutation": False},
    "ippo": None,
}
# the same learners trained against the suite's attackers too (`gm_suite_config`); not in the default set
SUITE_SUFFIX = "+suite"
SUITE_TRAINED = ("td3", "ga-td3", "gm-td3")
ARMS: dict[str, dict | None] = {**SWITCHES, **{a + SUITE_SUFFIX: SWITCHES[a] for a in SUITE_TRAINED}}
DEFAULT_ARMS = tuple(SWITCHES)            # the six the comparison is about
BASELINES = ("hunting", "guard", "corner", "pretrained")   # the hand-written pursuits and the current default
# the steps the issue asks about, better-claimed first: each is tested paired on the pair's worst member
PAIRS = (("gm-td3", "ga-td3"), ("ga-td3", "td3"), ("gm-td3", "gm-td3-no-mmd"),
         ("gm-td3", "gm-td3-no-stable-mutation"), ("gm-td3", "ippo"), ("gm-td3", "hunting"),
         ("gm-td3", "guard"), ("gm-td3", "corner"), ("gm-td3", "pretrained"),
         *((a + SUITE_SUFFIX, a) for a in SUITE_TRAINED), ("gm-td3+suite", "td3+suite"),
         ("gm-td3+suite", "hunting"), ("td3+suite", "hunting"))
UNREACHABLE_ENV_STEPS = 10**12            # the budget of a run the clock stops
REPO_ROOT = PRETRAINED_DIR.parent.parent


@dataclass(frozen=True)
class AblationConfig:
    arms: tuple = DEFAULT_ARMS
    seeds: tuple = (0, 1, 2)
    minutes: float = 20.0                 # wall-clock per run, the same for every arm
    env_steps: int = 0                    # 0: the clock alone stops a run; else this budget too (tests)
    gm_config: str = str(PRETRAINED_DIR / "gm_td3_scratch.toml")
    gm_suite_config: str = str(PRETRAINED_DIR / "gm_td3_suite.toml")     # the `+suite` arms'
    ppo_config: str = str(PRETRAINED_DIR / "ippo.toml")
    speed_ratios: tuple = (1.4, 2.0, 3.0, 4.0)
    eval_episodes: int = 500              # per run, member and ratio
    eval_seed: int = 1000                 # the test seeds: never used in training or selection
    enemies: tuple = SUITE
    baselines: tuple = BASELINES
    scenario: dict = dataclasses.field(default_factory=dict)   # ScenarioConfig fields for training and evaluation
                                                                # ({}: the default scenario)
    out_dir: str = "runs/ablation"
    runs_dir: str = "runs/ablation"

    @classmethod
    def reduced(cls) -> "AblationConfig":
        """A quick look on 2 cores: one seed, 8 min per run, 100 episodes per cell, ratios 1.4 / 2 / 4."""
        return cls(seeds=(0,), minutes=8.0, eval_episodes=100, speed_ratios=(1.4, 2.0, 4.0))

    def __post_init__(self):
        unknown = [a for a in self.arms if a not in ARMS]
        if unknown:
            raise ValueError(f"unknown arm(s) {unknown}; known: {list(ARMS)}")
        if self.minutes <= 0 and self.env_steps <= 0:
            raise ValueError("an ablation run needs minutes > 0 (equal wall-clock) or an env_steps budget")


def run_config(exp: AblationConfig, arm: str, seed: int):
    """The trainer config of one run: `exp`'s config file with the arm's switches, the seed and the budget."""
    budget = exp.env_steps or UNREACHABLE_ENV_STEPS
    if ARMS[arm] is None:
        from policies.ppo import PPOConfig
        return dataclasses.replace(PPOConfig.load(exp.ppo_config), seed=seed, env_steps=budget,
                                   max_minutes=exp.minutes)
    from policies.gm_td3 import GMTD3Config
    cfg = GMTD3Config.load(exp.gm_suite_config if arm.endswith(SUITE_SUFFIX) else exp.gm_config)
    return dataclasses.replace(cfg, env_steps=budget, max_minutes=exp.minutes,
                               fast=dataclasses.replace(cfg.fast, seed=seed),
                               evo=dataclasses.replace(cfg.evo, **ARMS[arm]))


def scenario_of(exp: AblationConfig) -> ScenarioConfig:
    return ScenarioConfig.from_dict(exp.scenario) if exp.scenario else ScenarioConfig()


def _train(exp: AblationConfig, arm: str, cfg, out: Path, log: Callable[[str], None]) -> None:
    if ARMS[arm] is None:
        from policies.ppo import train
    else:
        from policies.gm_td3 import train
    train(cfg, out, log=log, scenario=scenario_of(exp) if exp.scenario else None)


def _trained(out: Path, cfg) -> bool:
    """The run in `out` finished with this config. The stored config is read back through the config class, so a
    field added since the run was trained counts as its default (a new field's default is the old behaviour), and
    adding one does not retrain every cached run."""
    cfg_file = out / "config.json"
    if not ((out / "pursuer.pt").exists() and cfg_file.exists()):
        return False
    try:
        return type(cfg).from_dict(json.loads(cfg_file.read_text())) == cfg
    except (ValueError, TypeError):         # a key the config no longer has, or a value it cannot take
        return False


def _eval_settings(exp: AblationConfig, policy: str) -> dict:
    # the checkpoint's bytes too: a run trained again into the same folder must not reuse the old run's episodes
    checkpoint = PRETRAINED["pursuers"] if policy == "pretrained" else policy
    settings = {"policy": policy, "policy_sha256": file_sha256(checkpoint), "enemies": list(exp.enemies),
                "speed_ratios": list(exp.speed_ratios), "episodes": exp.eval_episodes, "seed": exp.eval_seed}
    if exp.scenario:                         # absent: the default scenario
        settings["scenario"] = scenario_of(exp).to_dict()
    return settings


def evaluate_policy(exp: AblationConfig, spec: str, path: Path, log: Callable[[str], None]) -> dict:
    """{member: {ratio (str): {"captured": [0/1 per episode], "breached": [...]}}}, read from `path` when it was
    flown with the same settings, else flown (`fly_suite`) and written there."""
    settings = _eval_settings(exp, spec)
    if path.exists():
        cached = json.loads(path.read_text())
        if cached.get("settings") == settings:
            return cached["flags"]
    from policies.loader import load_policy
    scenario = scenario_of(exp)
    flags: dict = {name: {} for name in member_names(exp.enemies)}
    for ratio in exp.speed_ratios:
        sc = scenario.replace(speed_ratio=ratio)
        pursuers = load_policy(spec, sc, "pursuers")
        results = fly_suite(sc, pursuers, exp.eval_episodes, exp.eval_seed, load=load_policy,
                            specs=tuple(exp.enemies))
        for name, r in results.items():
            flags[name][str(ratio)] = {"captured": (r["outcome"] == Outcome.CAPTURED).astype(int).tolist(),
                                       "breached": (r["outcome"] == Outcome.BREACHED).astype(int).tolist()}
            log(f"  {spec_label(spec)} vs {name} ratio {ratio}: captured "
                f"{sum(flags[name][str(ratio)]['captured'])}/{exp.eval_episodes}")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"settings": settings, "flags": flags}))
    return flags


def spec_label(spec: str) -> str:
    return Path(spec).parent.name if spec.endswith("pursuer.pt") else spec


def run_ablation(exp: AblationConfig, log: Callable[[str], None] = print) -> Path:
    """Train (or reuse) every run, evaluate (or reuse) every run and baseline, write tables and plots."""
    import torch
    torch.set_num_threads(1)                # as each trainer: one core per lane (see the module's docstring)
    runs, out_dir = Path(exp.runs_dir), Path(exp.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    flags: dict[str, list[dict]] = {}       # policy -> one flags dict per seed (baselines: one)
    training: dict[str, list[dict]] = {}    # arm -> per seed: wall, world steps, stopped_by, curve
    for arm in exp.arms:
        flags[arm], training[arm] = [], []
        for seed in exp.seeds:
            cfg = run_config(exp, arm, seed)
            out = runs / f"{arm}-s{seed}"
            if _trained(out, cfg):
                log(f"{out}: already trained, reusing")
            else:
                log(f"training {arm} seed {seed} for {exp.minutes:g} min -> {out}")
                _train(exp, arm, cfg, out, log)
            training[arm].append(_training_record(out))
            flags[arm].append(evaluate_policy(exp, str(out / "pursuer.pt"), out / "ablation_eval.json", log))
    for name in exp.baselines:
        flags[name] = [evaluate_policy(exp, name, runs / "baselines" / f"{name}_eval.json", log)]
    summary = summarise(exp, flags, training)
    (out_dir / "ablation.json").write_text(json.dumps(summary, indent=2))
    _plot_worst(summary, out_dir / "ablation_worst_case.png")
    _plot_members(summary, out_dir / "ablation_members.png")
    _plot_training(training, out_dir / "ablation_training.png")
    path = out_dir / "ABLATION.md"
    path.write_text(table(exp, summary))
    return path


def _training_record(out: Path) -> dict:
    """Wall time, world steps and how the run stopped (its checkpoint), and the curve of capture at ratio 1.4
    against the scripted enemy over wall time: validation episodes for the GM family (the `+suite` arms': half
    of them against the attackers), the training episodes for IPPO (it has no periodic held-out evaluation)."""
    from policies import checkpoint as ckpt
    meta = ckpt.load(out / "pursuer.pt", kind="actor").get("meta", {})
    curve, critic = [], None
    for line in (out / "metrics.jsonl").read_text().splitlines():
        m = json.loads(line)
        if "time/wall_s" not in m:
            continue
        if "critic/mc_abs_err" in m:        # the GM family: the critic against Monte-Carlo returns, held out
            critic = {"mc_abs_err": m["critic/mc_abs_err"], "mc_abs_dev": m["critic/mc_abs_dev"]}
        y = m.get("val/capture_rate", m.get("train/capture_rate") if m.get("train/episodes") else None)
        if y is not None:
            curve.append([m["time/wall_s"] / 60.0, y])
    return {"wall_s": meta.get("wall_s"), "world_steps": meta.get("world_steps"),
            "stopped_by": meta.get("stopped_by"), "critic": critic, "curve": curve}


def _pooled(per_seed: list[dict], member: str, ratio: str, key: str) -> np.ndarray:
    return np.concatenate([np.asarray(f[member][ratio][key], dtype=bool) for f in per_seed])


def _runs(per_seed: list[dict], member: str, ratio: str) -> np.ndarray:
    """[runs, episodes] capture flags (a baseline: one run)."""
    return np.stack([np.asarray(f[member][ratio]["captured"], dtype=bool) for f in per_seed])


def summarise(exp: AblationConfig, flags: dict, training: dict) -> dict:
    """Rates per policy, member and ratio; each policy's worst case per ratio; the paired steps."""
    members = member_names(exp.enemies)
    ratios = [str(r) for r in exp.speed_ratios]
    rates = {p: {m: {r: _rate(_pooled(f, m, r, "captured"), _pooled(f, m, r, "breached")) for r in ratios}
                 for m in members} for p, f in flags.items()}
    worst = {p: {r: min(members, key=lambda m: (rates[p][m][r]["capture"]["rate"], -rates[p][m][r]["breach"]))
                 for r in ratios} for p in flags}
    paired = {}
    for a, b in PAIRS:
        if a not in flags or b not in flags:
            continue
        cells = {}
        for r in ratios:
            m = min(members, key=lambda m: (min(rates[a][m][r]["capture"]["rate"], rates[b][m][r]["capture"]["rate"]),
                                            rates[a][m][r]["capture"]["rate"] + rates[b][m][r]["capture"]["rate"]))
            cells[r] = {"member": m, **paired_capture_over_seeds(_runs(flags[a], m, r), _runs(flags[b], m, r))}
        paired[f"{a} vs {b}"] = cells
    return {"config": dataclasses.asdict(exp), "members": members, "rates": rates, "worst": worst,
            "paired": paired, "training": {a: [{k: v for k, v in t.items() if k != "curve"} for t in ts]
                                           for a, ts in training.items()},
            "curves": {a: [t["curve"] for t in ts] for a, ts in training.items()},
            "measured": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "machine": _machine()}


def _machine() -> str:
    """The CPU model (Linux /proc/cpuinfo, else the platform's words) and the cores this process may use."""
    model = platform.processor() or platform.machine()
    try:
        model = next(line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                     if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    import os
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return f"{model}, {cores} cores"


def _rate(captured: np.ndarray, breached: np.ndarray) -> dict:
    r = Rate.of(int(captured.sum()), len(captured))
    return {"capture": {"count": r.count, "episodes": r.episodes, "rate": r.rate, "ci95": list(r.ci95)},
            "breach": float(breached.mean()) if len(breached) else 0.0}


def _pct(cell: dict) -> str:
    c = cell["capture"]
    return f"{100 * c['rate']:.0f}% [{100 * c['ci95'][0]:.0f}-{100 * c['ci95'][1]:.0f}]"


def table(exp: AblationConfig, s: dict) -> str:
    ratios = [str(r) for r in exp.speed_ratios]
    lines = [
        "# The ablation (`swarm experiment ablation`)",
        "",
        f"Written {s['measured']} on {s['machine']} (the runs trained there before it). Every arm trained from a "
        f"random start for {exp.minutes:g} min "
        f"of wall-clock per run (seeds {list(exp.seeds)}), one run at a time or two side by side, one torch thread "
        f"each; held out: episodes 0-{exp.eval_episodes - 1} of seed {exp.eval_seed} per run, member and ratio "
        f"(counts pooled over seeds; baselines on their {exp.eval_episodes} episodes), 3-6 pursuers, 6 NFZs, "
        "95% Wilson intervals. Worst case: the suite member the policy captures least often. The TD3-family arms "
        f"train on `{Path(exp.gm_config).name}`, those named `{SUITE_SUFFIX}` on `{Path(exp.gm_suite_config).name}`"
        " (the planning and feinting attackers in training too).",
        "",
        "![worst case](ablation_worst_case.png) ![members](ablation_members.png) "
        "![training](ablation_training.png)",
        "",
        "## Worst case over the suite (capture [95% CI], the member)",
        "",
        "Critic: its last held-out mean |Q - G_MC| against Monte-Carlo returns (scaled return units), and in "
        "brackets that of the best constant guess (the critic learns where the first is the smaller).",
        "",
        "| policy | wall min per run | world steps per run | critic | " + " | ".join(f"ratio {r}" for r in ratios)
        + " |",
        "|---|---|---|---|" + "---|" * len(ratios),
    ]
    for p in s["rates"]:
        t = s["training"].get(p)
        wall = f"{np.mean([x['wall_s'] for x in t]) / 60:.1f}" if t else "-"
        steps = f"{np.mean([x['world_steps'] for x in t]) / 1e6:.2f} M" if t else "-"
        critics = [x["critic"] for x in t or () if x.get("critic")]
        critic = (f"{np.mean([c['mc_abs_err'] for c in critics]):.2f} "
                  f"({np.mean([c['mc_abs_dev'] for c in critics]):.2f})") if critics else "-"
        cells = [f"{_pct(s['rates'][p][s['worst'][p][r]][r])} ({s['worst'][p][r]})" for r in ratios]
        lines.append(f"| {p} | {wall} | {steps} | {critic} | " + " | ".join(cells) + " |")
    lines += ["", "## Paired steps (same episodes, on the pair's worst member): the episodes a / b is ahead on, "
              "exact p",
              "", "On an episode the policy whose capture rate over its runs is the higher is ahead (with one run "
              "each: the episodes only a / only b captured; a side with more runs is ahead more often by chance). p: "
              "exact two-sided test stratified by episode, every run of the two exchangeable on each episode under "
              "the null (with one run each, McNemar's), which accounts for that.",
              "", "| a vs b | " + " | ".join(f"ratio {r}" for r in ratios) + " |", "|---|" + "---|" * len(ratios)]
    for name, cells in s["paired"].items():
        row = [f"{c['ahead_a']} / {c['ahead_b']} (p = {c['p']:.2g}; {c['member']})" for c in cells.values()]
        lines.append(f"| {name} | " + " | ".join(row) + " |")
    for r in ratios:
        lines += ["", f"## Every member at ratio {r} (capture [95% CI])", "",
                  "| policy | " + " | ".join(s["members"]) + " |", "|---|" + "---|" * len(s["members"])]
        for p in s["rates"]:
            lines.append(f"| {p} | " + " | ".join(_pct(s["rates"][p][m][r]) for m in s["members"]) + " |")
    config = json.dumps(dataclasses.asdict(exp)).replace(str(REPO_ROOT) + "/", "")    # paths as in the repository
    lines += ["", f"Config: `{config}`", ""]
    return "\n".join(lines)


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _finish(plt, fig, ax, path: Path) -> None:
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _errorbar(ax, x, cells: list[dict], label: str, dashed: bool) -> None:
    y = np.array([c["capture"]["rate"] for c in cells]) * 100
    err = np.array([[c["capture"]["rate"] - c["capture"]["ci95"][0], c["capture"]["ci95"][1] - c["capture"]["rate"]]
                    for c in cells]).T.clip(min=0.0) * 100     # (Wilson's bounds can miss the rate by an ulp)
    ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=label, linestyle="--" if dashed else "-")


def _plot_worst(s: dict, path: Path) -> None:
    plt = _plt()
    ratios = [str(r) for r in s["config"]["speed_ratios"]]
    x = [float(r) for r in ratios]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for p, by_member in s["rates"].items():
        _errorbar(ax, x, [by_member[s["worst"][p][r]][r] for r in ratios], p, p in s["config"]["baselines"])
    ax.set_xlabel("enemy / pursuer maximum speed")
    ax.set_ylabel("capture rate (%), worst suite member, 95% Wilson")
    ax.set_title("Ablation: worst case over the enemy suite")
    _finish(plt, fig, ax, path)


def _plot_members(s: dict, path: Path) -> None:
    plt = _plt()
    ratios = [str(r) for r in s["config"]["speed_ratios"]]
    x = [float(r) for r in ratios]
    fig, axes = plt.subplots(1, len(s["members"]), figsize=(4.2 * len(s["members"]), 4), squeeze=False,
                             sharey=True)
    for ax, m in zip(axes[0], s["members"]):
        for p, by_member in s["rates"].items():
            _errorbar(ax, x, [by_member[m][r] for r in ratios], p, p in s["config"]["baselines"])
        ax.set_title(f"against {m}", fontsize=9)
        ax.set_xlabel("speed ratio")
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("capture rate (%)")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _plot_training(training: dict, path: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i, (arm, runs) in enumerate(training.items()):
        for j, t in enumerate(runs):
            if t["curve"]:
                c = np.array(t["curve"])
                ax.plot(c[:, 0], 100 * c[:, 1], color=f"C{i}", alpha=0.8, label=arm if j == 0 else None)
    ax.set_xlabel("wall-clock (min)")
    ax.set_ylabel("capture at ratio 1.4 vs scripted (%)")
    ax.set_title("During training (GM family: validation episodes; IPPO: its training episodes)", fontsize=9)
    _finish(plt, fig, ax, path)

"""The paper's comparison on our world: TD3, GA-TD3 and GM-TD3 with the same episode budget, several seeds.

- Fig. 19 analogue: training success rate (captures among all learner episodes of a generation, smoothed)
  against training episodes.
- Fig. 20 analogue: capture rate of each run's shipped actor against the enemy/pursuer speed ratio, on held-out
  evaluation seeds, with the scripted pursuit baseline (and the residual runs' base, where that is another
  pursuit); counts pooled over training seeds, 95% Wilson intervals. With `eval_evaders`, every run and
  baseline meets each of those enemies, one panel and one table each, and every algorithm is paired with the
  last one (GM-TD3 by default) on the same episodes (exact McNemar p, `sim.evaluate.paired_capture`).
Writes PNG plots and a markdown table into `out_dir` (runs/experiment/ by default; docs/experiments/ keeps the
reported ones). Trained runs are cached in `runs_dir` (a run whose config matches and that finished is not trained
again).
"""

from __future__ import annotations

import dataclasses
import json
import platform
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable

import numpy as np

from sim.evaluate import Rate, paired_capture, run_episodes, summarise
from sim.world import Outcome
from policies import checkpoint as ckpt
from policies import scripted
from policies.residual import base_pursuit
from policies.config import TrainConfig
from policies.train import METRICS_FILE, train


@dataclass(frozen=True)
class ExperimentConfig:
    algos: tuple = ("td3", "ga-td3", "gm-td3")
    seeds: tuple = (0, 1, 2)
    episodes: int = 3000                  # training episodes per run (the paper's 3000)
    evader: str = "scripted"              # enemy during training: scripted | td3 (co-trained) | PATH (frozen);
                                          # evaluation meets it too unless `eval_evaders` is set (a frozen PATH:
                                          # the scripted enemy, as before)
    eval_evaders: tuple = ()              # enemy specs every run and baseline is evaluated against
                                          # (`policies.loader`: scripted | PATH | PATH+safety | module:function)
    speed_ratios: tuple = (1.0, 1.4, 2.0, 3.0, 4.0)
    eval_episodes: int = 200              # per algorithm, seed and ratio
    eval_seed: int = 20_000               # held out: training draws its own worlds, validation uses 10_000
    train: dict = field(default_factory=dict)   # TrainConfig overrides shared by every run
    out_dir: str = "runs/experiment"      # plots and table, beside the cached runs
    runs_dir: str = "runs/experiment"

    @classmethod
    def reduced(cls) -> "ExperimentConfig":
        """A quick look: one seed, a short budget, fewer evaluation episodes."""
        return cls(seeds=(0,), episodes=400, eval_episodes=60, speed_ratios=(1.4, 2.0, 4.0))


def run_config(exp: ExperimentConfig, algo: str, seed: int) -> TrainConfig:
    return TrainConfig.from_dict({**exp.train, "algo": algo, "seed": seed, "episodes": exp.episodes,
                                  "evader": exp.evader})


def _trained(out: Path, cfg: TrainConfig) -> bool:
    cfg_file, done = out / "config.json", out / "pursuer.pt"
    if not (cfg_file.exists() and done.exists()):
        return False
    from policies.config import algo_preset
    return json.loads(cfg_file.read_text()) == json.loads(json.dumps(algo_preset(cfg).to_dict()))


def run_experiment(exp: ExperimentConfig, log: Callable[[str], None] = print) -> Path:
    runs, out_dir = Path(exp.runs_dir), Path(exp.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    curves: dict[str, list[np.ndarray]] = {a: [] for a in exp.algos}
    wall: dict[str, list[float]] = {a: [] for a in exp.algos}
    base = TrainConfig.from_dict({**exp.train, "evader": exp.evader})
    scenario = base.scenario_config()
    enemies = _enemies(exp, scenario)                 # label -> (run folder or None) -> enemy policy
    # rates[enemy][policy][ratio] = [captured, defended, episodes]; captured[enemy][algo][ratio]: per episode,
    # seeds concatenated in order (every run flies the same episodes, so two algorithms pair episode by episode)
    rates: dict[str, dict] = {e: {} for e in enemies}
    captured: dict[str, dict] = {e: {a: {r: [] for r in exp.speed_ratios} for a in exp.algos} for e in enemies}
    for algo in exp.algos:
        for e in enemies:
            rates[e][algo] = {r: [0, 0, 0] for r in exp.speed_ratios}
        for seed in exp.seeds:
            cfg = run_config(exp, algo, seed)
            out = runs / f"{algo}-s{seed}"
            if _trained(out, cfg):
                log(f"{out}: already trained, reusing")
            else:
                log(f"training {algo} seed {seed} -> {out}")
                train(cfg, out, log=log)
            metrics = [json.loads(x) for x in (out / METRICS_FILE).read_text().splitlines()]
            curves[algo].append(np.array([[m["episodes"], m["charts/success_all"]] for m in metrics]))
            wall[algo].append(metrics[-1]["time/wall_s"])
            policy = ckpt.load_actor_policy(out / "pursuer.pt", scenario)
            for e, enemy_for in enemies.items():
                for ratio in exp.speed_ratios:
                    sc = scenario.replace(speed_ratio=ratio)
                    rep, caught = _evaluate(sc, policy, enemy_for(out, sc), exp.eval_episodes, exp.eval_seed)
                    _add(rates[e][algo][ratio], rep)
                    captured[e][algo][ratio].append(caught)
                    log(f"  {algo} s{seed}{_against(e)} ratio {ratio}: capture {rep.success}, "
                        f"defended {rep.defended}")
    # the scripted pursuit, and the residual runs' base where that is another one (policies.residual)
    names = dict.fromkeys(["scripted", base.residual_base])   # (the config allows another base only with a scale)
    baselines: dict[str, dict] = {e: {} for e in enemies}
    for e, enemy_for in enemies.items():
        for name in names:
            cells = baselines[e][f"{name} baseline"] = {}
            for ratio in exp.speed_ratios:
                sc = scenario.replace(speed_ratio=ratio)
                n = exp.eval_episodes * len(exp.seeds)
                rep, _ = _evaluate(sc, base_pursuit(name), enemy_for(None, sc), n, exp.eval_seed)
                cells[ratio] = _add([0, 0, 0], rep)
                log(f"  {name}{_against(e)} ratio {ratio}: capture {rep.success}, defended {rep.defended}")
    paired = _paired(captured, exp.algos, exp.speed_ratios) if exp.eval_evaders else {}
    _plot_curves(curves, out_dir / "fig19_success_vs_episodes.png")
    _plot_ratios(rates, baselines, exp.speed_ratios, out_dir / "fig20_success_vs_speed_ratio.png")
    table = _table(exp, rates, baselines, wall, scenario, paired)
    path = out_dir / "EXPERIMENT_PAPER.md"
    path.write_text(table)
    return path


def _paired(captured: dict, algos: tuple, ratios: tuple) -> dict:
    """enemy -> algo -> ratio -> `paired_capture` of that algo (a) against the last one (b), same episodes."""
    last = algos[-1]
    return {e: {a: {r: paired_capture(np.concatenate(by_algo[a][r]), np.concatenate(by_algo[last][r]))
                    for r in ratios} for a in algos[:-1]} for e, by_algo in captured.items()}


def _evaluate(sc, pursuers, evader, episodes: int, seed: int):
    """The report and the per-episode capture flags (episodes 0..episodes-1 of `seed`)."""
    results = run_episodes(sc, pursuers, evader, episodes, seed)
    return summarise(sc, results, seed), results["outcome"] == Outcome.CAPTURED


def _add(cell: list, rep) -> list:
    cell[0] += rep.success.count
    cell[1] += rep.defended.count
    cell[2] += rep.episodes
    return cell


def _against(label: str) -> str:
    return f" vs {label}" if label else ""


def _enemies(exp: ExperimentConfig, scenario) -> dict[str, Callable]:
    """Label -> fn(run folder or None for a baseline, scenario) -> enemy policy. Without `eval_evaders` one
    unlabelled entry: the enemy the runs trained against (`_evader`). Each spec is loaded once here, so a bad one
    fails before any training."""
    if not exp.eval_evaders:
        return {"": lambda run, sc: _evader(exp, run, sc)}
    from policies.loader import load_policy, spec_name
    out = {}
    for spec in exp.eval_evaders:
        load_policy(spec, scenario, "evader")          # refuses a bad spec or checkpoint now, not after training
        out[spec_name(spec)] = lambda run, sc, spec=spec: load_policy(spec, sc, "evader")
    return out


def _evader(exp: ExperimentConfig, run: Path | None, sc) -> Callable:
    """The enemy the runs trained against: scripted, or (co-trained) each run's own enemy; the scripted
    baseline meets the scripted enemy in both cases."""
    if exp.evader == "td3" and run is not None:
        return ckpt.load_actor_policy(run / "evader.pt", sc)
    return scripted.evader


def _smooth(y: np.ndarray, width: int = 5) -> np.ndarray:
    if len(y) < width:
        return y
    kernel = np.ones(width) / width
    return np.convolve(np.pad(y, (width // 2, width - 1 - width // 2), mode="edge"), kernel, mode="valid")


def _plot_curves(curves: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for algo, runs in curves.items():
        if not runs:
            continue
        grid = np.linspace(0, min(r[-1, 0] for r in runs), 60)
        ys = np.array([np.interp(grid, r[:, 0], _smooth(r[:, 1])) for r in runs])
        ax.plot(grid, 100 * ys.mean(0), label=f"{algo} ({len(runs)} seeds)")
        if len(runs) > 1:
            ax.fill_between(grid, 100 * ys.min(0), 100 * ys.max(0), alpha=0.2)
    ax.set_xlabel("training episodes")
    ax.set_ylabel("training capture rate (%)")
    ax.set_title("Capture rate during training (cf. paper Fig. 19)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_ratios(rates: dict, baselines: dict, ratios: tuple, path: Path) -> None:
    """One panel per enemy (`rates` and `baselines` keyed by enemy label, then policy, then ratio)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(rates), figsize=(6 * len(rates), 4), squeeze=False)
    for ax, enemy in zip(axes[0], rates):
        for name, cells in {**rates[enemy], **baselines[enemy]}.items():
            r = [Rate.of(cells[x][0], cells[x][2]) for x in ratios]
            y = np.array([c.rate for c in r]) * 100
            err = np.array([[c.rate - c.ci95[0], c.ci95[1] - c.rate] for c in r]).T * 100
            ax.errorbar(ratios, y, yerr=err, marker="o", capsize=3, label=name,
                        linestyle="--" if name in baselines[enemy] else "-")
        ax.set_xlabel("enemy / pursuer maximum speed")
        ax.set_ylabel("capture rate (%), 95% Wilson")
        ax.set_title("Capture rate vs speed ratio (cf. paper Fig. 20)" + (f"\nagainst {enemy}" if enemy else ""))
        ax.set_ylim(0, 100)
        ax.legend()
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _table(exp: ExperimentConfig, rates: dict, baselines: dict, wall: dict, scenario, paired: dict) -> str:
    when = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    against = (f"against each of {', '.join(rates)} (one table each)" if exp.eval_evaders
               else "against the enemy of training (a frozen enemy: the scripted one)")
    lines = [
        "# The paper's comparison on our world (`swarm experiment paper`)",
        "",
        f"Measured {when} on {platform.machine()} ({_cpus()} CPU cores, shared), training seeds "
        f"{list(exp.seeds)}, {exp.episodes} training episodes per run, enemy during training: {_trained_against(exp)}. "
        f"Evaluation {against}: {exp.eval_episodes} episodes per run and ratio on held-out seed {exp.eval_seed} "
        f"(counts pooled over seeds), 3-6 pursuers, {scenario.n_nfz} NFZs, the training scenario (its overrides, "
        "if any, are in the config below; reward weights do not change outcomes). Capture = success; "
        "defended = no breach (capture, time limit or the enemy lost).",
        "",
        "![training curves](fig19_success_vs_episodes.png) ![speed ratio](fig20_success_vs_speed_ratio.png)",
    ]
    last = exp.algos[-1]
    for enemy in rates:
        lines += [""] + ([f"## Against {enemy}", ""] if enemy else [])
        lines += ["| policy | mean training wall time | " + " | ".join(f"ratio {r}: capture / defended"
                                                                       for r in exp.speed_ratios) + " |",
                  "|---|---|" + "---|" * len(exp.speed_ratios)]
        for name, cells in {**rates[enemy], **baselines[enemy]}.items():
            t = f"{np.mean(wall[name]) / 60:.1f} min" if name in wall and wall[name] else "-"
            row = [f"{_pct(Rate.of(cells[r][0], cells[r][2]))} / {_pct(Rate.of(cells[r][1], cells[r][2]))}"
                   for r in exp.speed_ratios]
            lines.append(f"| {name} | {t} | " + " | ".join(row) + " |")
        for algo, by_ratio in paired.get(enemy, {}).items():
            cells = [f"{c['only_a']} / {c['only_b']} (p = {c['mcnemar_p']:.2g})" for c in by_ratio.values()]
            lines.append(f"| only {algo} / only {last}, same episodes | - | " + " | ".join(cells) + " |")
    lines += ["", f"Config: `{json.dumps(dataclasses.asdict(exp))}`", ""]
    return "\n".join(lines)


def _trained_against(exp: ExperimentConfig) -> str:
    """The training enemy, with the frozen ones that take turns with it and the scripted enemy's share."""
    enemies = [exp.evader, *exp.train.get("more_evaders", ())]
    text = " and ".join(enemies) + (" (taking turns over the worlds)" if len(enemies) > 1 else "")
    share = exp.train.get("scripted_evader_share", 0.0)
    attackers = exp.train.get("attacker_share", 0.0)
    return (text + (f", the scripted enemy in {100 * share:.0f}% of the worlds" if share else "")
            + (f", the planning and feinting attackers in {100 * attackers:.0f}%" if attackers else ""))


def _pct(r: Rate) -> str:
    return f"{100 * r.rate:.0f}% [{100 * r.ci95[0]:.0f}-{100 * r.ci95[1]:.0f}] (n={r.episodes})"


def _cpus() -> int:
    import os
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 0)

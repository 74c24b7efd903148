"""PNG plots from a run log (matplotlib, Agg): training curves per generation and evaluation tables.

    paths = write_plots("runs/train/run.mcap", "runs/train/plots")   # -> [training_curves.png, eval_<name>.png, ...]
"""

from __future__ import annotations

from pathlib import Path

from logs import schemas as S
from logs.reader import RunLogFile, open_run


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def training_series(run: RunLogFile) -> dict[str, list]:
    """Columns per generation: generation, fitness_max/mean/min, success_rate, and every loss/scalar name."""
    cols: dict[str, list] = {"generation": []}
    rows = [m.decoded for m in run.messages({S.T_TRAIN_METRICS})]
    names = sorted({k for r in rows for k in (*r.get("losses", {}), *r.get("scalars", {}))})
    for key in ("fitness_max", "fitness_mean", "fitness_min", "success_rate", *names):
        cols[key] = []
    for r in rows:
        cols["generation"].append(r["generation"])
        fit = r.get("fitness") or []
        cols["fitness_max"].append(max(fit) if fit else float("nan"))
        cols["fitness_mean"].append(sum(fit) / len(fit) if fit else float("nan"))
        cols["fitness_min"].append(min(fit) if fit else float("nan"))
        cols["success_rate"].append(float("nan") if r.get("success_rate") is None else r["success_rate"])
        merged = {**r.get("losses", {}), **r.get("scalars", {})}
        for n in names:
            cols[n].append(merged.get(n, float("nan")))
    return cols


def plot_training(run: RunLogFile, out_png: Path) -> Path | None:
    cols = training_series(run)
    if not cols["generation"]:
        return None
    plt = _pyplot()
    extra = [k for k in cols if k not in ("generation", "fitness_max", "fitness_mean", "fitness_min", "success_rate")]
    fig, axes = plt.subplots(1, 3 if extra else 2, figsize=(15 if extra else 10, 4), constrained_layout=True)
    g = cols["generation"]
    ax = axes[0]
    ax.fill_between(g, cols["fitness_min"], cols["fitness_max"], alpha=0.25, label="min-max")
    ax.plot(g, cols["fitness_mean"], label="mean")
    ax.plot(g, cols["fitness_max"], label="best")
    ax.set(title="fitness per generation", xlabel="generation", ylabel="fitness")
    ax.legend()
    axes[1].plot(g, cols["success_rate"], color="tab:green")
    axes[1].set(title="success rate", xlabel="generation", ylabel="captured fraction", ylim=(-0.02, 1.02))
    if extra:
        for k in extra:
            axes[2].plot(g, cols[k], label=k)
        axes[2].set(title="losses and scalars", xlabel="generation")
        axes[2].legend(fontsize="small")
    for a in axes:
        a.grid(alpha=0.3)
    fig.suptitle(f"{run.path.name} ({run.metadata.get('command', '?')})")
    fig.savefig(out_png, dpi=110)
    plt.close(fig)
    return out_png


def plot_eval_tables(run: RunLogFile, out_dir: Path) -> list[Path]:
    plt = _pyplot()
    paths = []
    for msg in run.messages({S.T_EVAL}):
        body = msg.decoded
        columns, rows = body["columns"], body["rows"]
        cells = [[_fmt(r.get(c, "")) for c in columns] for r in rows]
        fig, ax = plt.subplots(figsize=(max(4.0, 1.6 * len(columns)), 0.6 + 0.35 * (len(rows) + 1)))
        ax.axis("off")
        table = ax.table(cellText=cells or [[""] * len(columns)], colLabels=columns, loc="center")
        table.auto_set_font_size(False)
        table.set_fontsize(9)
        ax.set_title(body["name"])
        safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in body["name"]) or "eval"
        path = out_dir / f"eval_{safe}.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
    return paths


def _fmt(v) -> str:
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def write_plots(run_path: str | Path, out_dir: str | Path) -> list[Path]:
    """Every plot the run log supports; returns the PNG paths written (none if it has no metrics)."""
    run = open_run(run_path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [p for p in [plot_training(run, out / "training_curves.png")] if p]
    return paths + plot_eval_tables(run, out)

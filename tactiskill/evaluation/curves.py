"""Learning curves of evaluated runs, and whether a row still learns at the end of its budget.

A run's training curves are its CSV logger's scalars (``logs/csv/scalars/<name>.csv``, ``frames,value``
rows; ``logger=csv``, which the sweeps use). A row is the report's (method and launch overrides but the
seed), the robot configuration kept apart (each trains its own policy). Per run and curve, the means
over four equal spans of the frames (quarters); a row's *late rise* is the fourth quarter's mean minus
the second's (the first holds the start-up transient), mean ± sample std over its runs (seeds) and a 95 %
Student-t interval. A row still learns where that interval lies above 0; with one run, no interval.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .report import _order, condition, label, run_overrides

CURVES = (("reward/total", "training reward per step"), ("episode/success_rate", "training success rate"),
          ("episode/frame_mean", "episode length (frames)"))
# what the policy learned besides the total: the tactile terms of the reward per step (weighted, summed over the
# hands) and the residual's size, its prior sum_d mu_d^2 (batch mean) and its mean exploration std
TERMS = (("reward/guidance", "guidance"), ("reward/alignment", "alignment"), ("reward/safety", "safety"),
         ("train/loss_residual_l2", "residual Σμ²"), ("train/residual_std", "residual σ"))


def read_curve(run_dir: Path, name: str) -> np.ndarray | None:
    """``[k, 2]`` (frames, value) of one logged scalar, None when the run did not log it as CSV."""
    path = Path(run_dir) / "logs" / "csv" / "scalars" / f"{name}.csv"
    if not path.is_file():
        return None
    a = np.loadtxt(path, delimiter=",", ndmin=2)
    if a.shape[1] != 2 or not len(a):
        raise ValueError(f"curves: {path} is not frames,value rows (shape {a.shape})")
    return a


def quarters(curve: np.ndarray) -> np.ndarray:
    """Mean value over each quarter of the frames the curve spans, ``[4]`` (nan for an empty quarter)."""
    f, v = curve[:, 0], curve[:, 1]
    edges = np.linspace(f.min(), f.max(), 5)
    which = np.clip(np.searchsorted(edges, f, side="right") - 1, 0, 3)
    return np.array([v[which == q].mean() if (which == q).any() else np.nan for q in range(4)])


def runs_by_row(files) -> dict[tuple, list[Path]]:
    """Run directories of each (method, overrides but the seed and the reward option) row."""
    rows: dict[tuple, list[Path]] = {}
    for f in map(Path, files):
        m = json.loads(f.read_text())
        rows.setdefault((m["reward"], condition(run_overrides(f, m), ("reward",))), []).append(f.parent.parent)
    return dict(sorted(rows.items(), key=lambda kv: _order(kv[0])))


def _cell(v: np.ndarray, dec: int) -> str:
    from scipy import stats

    if len(v) < 2:
        return f"{v.mean():+.{dec}f}"
    half = stats.t.ppf(0.975, len(v) - 1) * v.std(ddof=1) / np.sqrt(len(v))
    return f"{v.mean():+.{dec}f} ± {v.std(ddof=1):.{dec}f} [{v.mean() - half:+.{dec}f}, {v.mean() + half:+.{dec}f}]"


def late_rise(files) -> str:
    """A Markdown table per row: n, the reward's quarter means (over the runs), and the late rise of the
    reward and of the success rate (see the module doc); empty when no run logged CSV curves."""
    lines = []
    for key, runs in runs_by_row(files).items():
        q = {name: np.array([quarters(c) for c in (read_curve(r, name) for r in runs) if c is not None])
             for name, _ in CURVES[:2]}
        rew, suc = q["reward/total"], q["episode/success_rate"]
        if not len(rew):
            continue
        means = " / ".join(f"{x:.3f}" for x in rew.mean(0))
        lines.append(f"| {label(key)} | {len(rew)} | {means} | {_cell(rew[:, 3] - rew[:, 1], 3)} | "
                     + (f"{_cell(100 * (suc[:, 3] - suc[:, 1]), 1)} pp |" if len(suc) else "– |"))
    if not lines:
        return ""
    head = ["Learning curves: the training reward's mean per quarter of the frames, and the late rise (fourth "
            "quarter minus second; mean ± std [95 % interval] over the runs) of the reward and of the training "
            "success rate:", "", "| Row | n | reward by quarter | late rise: reward | late rise: success |",
            "|---|---|---|---|---|"]
    return "\n".join(head + lines) + "\n"


def terms(files) -> str:
    """A Markdown table per row: each curve of :data:`TERMS`, its mean over the runs in the first quarter of the
    frames and in the last (``first → last``; – where the runs did not log it); n counts the runs that logged
    any; empty when none did."""
    lines = []
    for key, runs in runs_by_row(files).items():
        curves = [{name: c for name, _ in TERMS if (c := read_curve(r, name)) is not None} for r in runs]
        curves = [c for c in curves if c]  # the runs that logged any
        if not curves:
            continue
        cells = []
        for name, _ in TERMS:
            q = np.array([quarters(c[name]) for c in curves if name in c])
            cells.append(f"{q[:, 0].mean():.4f} → {q[:, 3].mean():.4f}" if len(q) else "–")
        lines.append(f"| {label(key)} | {len(curves)} | " + " | ".join(cells) + " |")
    if not lines:
        return ""
    head = ["What the policy learned besides the total: the tactile terms of the training reward per step and the "
            "residual's size (its prior Σμ², the batch mean, and its mean exploration std σ, in residual units), "
            "the mean over the runs in the first quarter of the frames → in the last:", "",
            "| Row | n | " + " | ".join(t for _, t in TERMS) + " |", "|---|---|" + "---|" * len(TERMS)]
    return "\n".join(head + lines) + "\n"


def figure(files, path: Path, smooth: int = 25) -> Path:
    """One panel per curve of :data:`CURVES`, one line per run (a moving mean over ``smooth`` points),
    coloured by method, dashed for the left hand and dotted for both hands."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = runs_by_row(files)
    fig, axes = plt.subplots(1, len(CURVES), figsize=(5.2 * len(CURVES), 3.8))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    styles = {"robot=inspire_left": "--", "robot=inspire_bimanual": ":"}
    methods = list(dict.fromkeys(method for method, _ in rows))
    for key, runs in rows.items():
        i = methods.index(key[0])  # a method's colour, whatever the configuration
        style = next((s for o, s in styles.items() if o in key[1]), "-")
        for j, run in enumerate(runs):
            for ax, (name, _) in zip(axes, CURVES):
                c = read_curve(run, name)
                if c is None:
                    continue
                k = max(1, min(smooth, len(c)))
                v = np.convolve(c[:, 1], np.ones(k) / k, mode="valid")
                ax.plot(c[k - 1:, 0] / 1e6, v, style, color=colors[i % len(colors)], lw=1.2,
                        label=label(key) if j == 0 else None)
    for ax, (_, title) in zip(axes, CURVES):
        ax.set_xlabel("training frames (millions)")
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    tmp.replace(path)
    return path

"""Render one sequence as a PNG: tactile heat maps, finger forces vs phases, wrist/object paths."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import layout as L
from .align import AlignedSequence

PHASE_COLORS = {"approach": "#dddddd", "grasp": "#ffd8a8", "manipulate": "#c3e6cb", "release": "#f5c6cb"}


def instants(al: AlignedSequence, k: int = 4) -> list[float]:
    """Default heat-map instants: the middle of each annotated phase (else evenly spaced)."""
    mids = [0.5 * (a + b) for _, a, b in al.annotations.phases if al.time[0] <= 0.5 * (a + b) <= al.time[-1]]
    return mids[:k] if len(mids) >= 2 else list(np.linspace(al.time[0], al.time[-1], k + 2)[1:-1])


def render_sequence(al: AlignedSequence, path: Path, at: list[float] | None = None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    at = at or instants(al)
    sides = list(al.hands)
    vmax = max(1e-3, max(float(np.percentile(h.taxel_force[h.taxel_force > 0], 99)) if np.any(h.taxel_force > 0)
                         else 1.0 for h in al.hands.values()))
    ncol = max(len(at), 3)
    fig = plt.figure(figsize=(3.0 * ncol, 2.6 * len(sides) + 5.5))
    gs = fig.add_gridspec(len(sides) + 2, ncol, height_ratios=[2.6] * len(sides) + [2.6, 2.6])
    for r, side in enumerate(sides):
        h = al.hands[side]
        for c, ti in enumerate(at):
            ax = fig.add_subplot(gs[r, c])
            k = int(np.argmin(np.abs(al.time - ti)))
            grid = L.to_grid(h.taxel_force[k], side)
            im = ax.imshow(grid, cmap="viridis", vmin=0, vmax=vmax)
            ax.set_title(f"{side} t={al.time[k]:.2f}s  ΣF={h.f_human[k].sum():.1f}N", fontsize=8)
            ax.axis("off")
        fig.colorbar(im, ax=fig.axes[-1], fraction=0.046, label="taxel force (N)")
    ax = fig.add_subplot(gs[len(sides), :])
    for name, a, b in al.annotations.phases:
        ax.axvspan(a, b, color=PHASE_COLORS.get(name, "#eeeeee"), alpha=0.6, lw=0)
        ax.text(0.5 * (a + b), 1.0, name, transform=ax.get_xaxis_transform(), ha="center", va="bottom", fontsize=7)
    for side in sides:
        for i, f in enumerate(L.FINGERS):
            ax.plot(al.time, al.hands[side].f_human[:, i], ls="-" if side == "right" else "--",
                    color=f"C{i}", label=f"{side} {f}", lw=1.2)
    ax.set_ylabel("F_human (N)")
    ax.legend(ncol=5, fontsize=6, loc="upper right")
    ax.set_xlim(al.time[0], al.time[-1])
    ax = fig.add_subplot(gs[len(sides) + 1, :])
    for side in sides:
        for j, axn in enumerate("xyz"):
            ax.plot(al.time, al.hands[side].wrist_pos[:, j], color=f"C{j}", ls="-" if side == "right" else "--",
                    label=f"{side} wrist {axn}")
    for name, o in al.objects.items():
        for j, axn in enumerate("xyz"):
            ax.plot(al.time, o.pos[:, j], color=f"C{j}", ls=":", lw=2, label=f"{name} {axn}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("position (m)")
    ax.legend(ncol=6, fontsize=6, loc="upper right")
    ax.set_xlim(al.time[0], al.time[-1])
    fig.suptitle(f"{al.sequence_id}: {al.annotations.task_id} ({al.annotations.side}) - {al.annotations.description}",
                 fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

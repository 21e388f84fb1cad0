"""The 162-cell tactile glove layout (TactiDex / EgoTactile-style glove).

A raw tactile frame is a vector of 162 integer ADC values, one per cell of the canonical glove map:

=========  ==========  ================================================================
indices    count       cells
=========  ==========  ================================================================
0-59       60          5 fingers x 12 pressure taxels, finger order thumb, index, middle,
                       ring, pinky; per finger 4 rows x 3 cols row-major: rows 0-1 on the
                       distal phalanx (fingertip pad), row 2 middle phalanx, row 3 proximal
60-131     72          palm pressure taxels, 5 rows of 12, 15, 15, 15, 15 (distal -> wrist)
132-161    30          5 bend (flexion) sensors drawn as 6 cells each (thumb..pinky); the 6
                       cells of one bend sensor carry the same channel
=========  ==========  ================================================================

Only the 132 pressure taxels measure force. Each pressure taxel belongs to one hand region
(``<finger>_tip``, ``<finger>_middle``, ``<finger>_proximal`` or ``palm``), the same names as the
robot's touch pads (:data:`tactiskill.sim.inspire.PADS`).
"""

from __future__ import annotations

import numpy as np

FINGERS = ("thumb", "index", "middle", "ring", "pinky")
NUM_CELLS = 162
NUM_PRESSURE = 132
FINGER_TAXELS = 12
PALM_ROWS = (12, 15, 15, 15, 15)
SEGMENT_OF_ROW = ("tip", "tip", "middle", "proximal")
GRID_SHAPE = (17, 19)


def _build():
    region, finger, kind, grid = [], [], [], []
    # finger columns on the canonical right-hand map (palm view, thumb on the right)
    col0 = {"pinky": 0, "ring": 4, "middle": 8, "index": 12, "thumb": 16}
    row0 = {"pinky": 1, "ring": 0, "middle": 0, "index": 0, "thumb": 5}
    for fi, f in enumerate(FINGERS):
        for r in range(4):
            for c in range(3):
                region.append(f"{f}_{SEGMENT_OF_ROW[r]}")
                finger.append(fi)
                kind.append("pressure")
                grid.append((row0[f] + r, col0[f] + c))
    for r, width in enumerate(PALM_ROWS):
        start = 0 if width == 15 else 1
        for c in range(width):
            region.append("palm")
            finger.append(-1)
            kind.append("pressure")
            grid.append((12 + r, start + c))
    for fi, f in enumerate(FINGERS):
        for k in range(6):
            region.append(f"{f}_bend")
            finger.append(fi)
            kind.append("bend")
            grid.append((row0[f] + 4 + k // 3, col0[f] + k % 3))
    return (np.array(region), np.array(finger), np.array(kind), np.array(grid, dtype=int))


REGION, FINGER_OF_CELL, KIND, GRID_POS = _build()
PRESSURE = np.flatnonzero(KIND == "pressure")
BEND = np.flatnonzero(KIND == "bend")
assert len(REGION) == NUM_CELLS and len(PRESSURE) == NUM_PRESSURE
assert len({tuple(p) for p in GRID_POS}) == NUM_CELLS  # no two cells share a grid square

REGIONS = tuple(dict.fromkeys(REGION[PRESSURE]))
"""The 16 pressure regions, in cell order."""


def finger_taxels(finger: int | str, segments=("tip", "middle", "proximal")) -> np.ndarray:
    """Indices of one finger's pressure taxels in the given segments."""
    name = FINGERS[finger] if isinstance(finger, int) else finger
    wanted = {f"{name}_{s}" for s in segments}
    return np.flatnonzero(np.isin(REGION, list(wanted)))


def region_taxels(region: str) -> np.ndarray:
    return np.flatnonzero(REGION == region)


def to_grid(values: np.ndarray, side: str = "right") -> np.ndarray:
    """Scatter a [..., 162] vector onto the [..., 17, 19] glove map (NaN outside the glove).

    The left hand is drawn mirrored (thumb on the left), as seen from its palm side.
    """
    values = np.asarray(values, dtype=float)
    out = np.full(values.shape[:-1] + GRID_SHAPE, np.nan)
    rows, cols = GRID_POS[:, 0], GRID_POS[:, 1]
    if side == "left":
        cols = GRID_SHAPE[1] - 1 - cols
    out[..., rows, cols] = values
    return out


def draw_layout(path) -> None:
    """Write the taxel -> region figure (used in docs/data_format.md)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    cmap = plt.get_cmap("tab20")
    fig, ax = plt.subplots(figsize=(8.5, 8))
    for i in range(NUM_CELLS):
        r, c = GRID_POS[i]
        reg = REGION[i]
        if reg == "palm":
            color = (0.75, 0.75, 0.75)
        else:
            f, seg = reg.split("_")
            color = cmap(4 * FINGERS.index(f) % 20)  # one hue per finger
            shade = {"tip": 1.0, "middle": 0.75, "proximal": 0.5, "bend": 0.3}[seg]
            color = tuple(shade * np.array(color[:3]) + (1 - shade) * 1.0)
        ax.add_patch(plt.Rectangle((c, -r), 0.95, 0.95, color=color, ec="k", lw=0.4))
        ax.text(c + 0.47, -r + 0.45, str(i), ha="center", va="center", fontsize=5.5)
    ax.set_xlim(-0.5, GRID_SHAPE[1] + 0.5)
    ax.set_ylim(-GRID_SHAPE[0] - 0.5, 1.5)
    ax.set_aspect("equal")
    ax.axis("off")
    handles = [Patch(color=(0.75, 0.75, 0.75), label="palm (60-131)")]
    for fi, f in enumerate(FINGERS):
        handles.append(Patch(color=cmap(4 * fi % 20), label=f"{f}: tip rows 0-1, middle row 2, "
                             f"proximal row 3 ({12 * fi}-{12 * fi + 11}); bend {132 + 6 * fi}-{137 + 6 * fi}"))
    ax.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, -0.16), fontsize=7, ncol=1)
    ax.set_title("TactiDex glove, right hand, palm view: cell index -> region\n"
                 "(darker shade = more proximal segment; faint = bend sensor cells)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)

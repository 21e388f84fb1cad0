"""The ablation table (paper Table 2) from evaluated runs, as Markdown and LaTeX (command line:
:mod:`tactiskill.report`).

Every ``eval/metrics.json`` under the given directories is one run; runs are grouped by reward
option (the method) and averaged over seeds (mean ± std). The base alone (PD replay) is one more row,
averaged over every run's base evaluation. The best value of each column is bold.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


METHOD_NAMES = {"replay": "PD replay (base)", "kinematic": "Kinematic Base", "no_bonus": "w/o bonus",
                "no_align": "w/o align", "no_safety": "w/o safety", "full": "TactiSkill (Full)"}
ORDER = ("replay", "kinematic", "no_bonus", "no_align", "no_safety", "full")
# (metric key, header, percent, higher is better)
COLUMNS = (("success_kin", "SR_kin", True, True), ("success_tac", "SR_tac", True, True),
           ("ote_t", "OTE-t (cm)", False, False), ("ote_r", "OTE-r (deg)", False, False),
           ("mpjpe", "MPJPE (cm)", False, False), ("tip_err", "TipErr (cm)", False, False),
           ("mtfe", "MTFE (N)", False, False), ("contact_f1", "Contact F1", False, True),
           ("peak_safe", "PeakSafe@3N", True, True), ("safe_tac", "SafeTac@3N", True, True))


def find_runs(paths) -> list[Path]:
    out = []
    for p in map(Path, paths):
        if not p.exists():
            raise FileNotFoundError(f"report: {p} does not exist")
        found = [p / "eval" / "metrics.json"] if (p / "eval" / "metrics.json").is_file() else sorted(p.rglob("eval/metrics.json"))
        if not found:
            raise FileNotFoundError(f"report: no eval/metrics.json under {p} (evaluate the run first)")
        out += found
    return out


def collect(files, split: str) -> dict[str, list[dict]]:
    groups: dict[str, list[dict]] = {}
    for f in files:
        m = json.loads(Path(f).read_text())
        if split not in m.get("policy", {}):
            raise KeyError(f"report: {f} has no {split!r} split (has {sorted(m.get('policy', {}))})")
        groups.setdefault(m["reward"], []).append(m["policy"][split])
        if split in m.get("base", {}):
            groups.setdefault("replay", []).append(m["base"][split])
    return groups


def table(groups: dict[str, list[dict]]) -> tuple[list[str], list[list[tuple[float, float]]]]:
    names = [k for k in ORDER if k in groups] + sorted(k for k in groups if k not in ORDER)
    cells = []
    for k in names:
        rows = groups[k]
        cells.append([(float(np.mean([r[c] for r in rows])), float(np.std([r[c] for r in rows]))) for c, *_ in COLUMNS])
    return names, cells


def _fmt(mean, std, pct, n):
    s = f"{100 * mean:.1f}" if pct else f"{mean:.2f}"
    if n > 1:
        s += f" ± {100 * std:.1f}" if pct else f" ± {std:.2f}"
    return s + ("%" if pct else "")


def render(groups, split: str) -> tuple[str, str]:
    names, cells = table(groups)
    best = []
    for j, (_, _, _, higher) in enumerate(COLUMNS):
        vals = [cells[i][j][0] for i in range(len(names))]
        best.append(max(vals) if higher else min(vals))
    md = ["| Method | n | " + " | ".join(c[1] for c in COLUMNS) + " |", "|---|---|" + "---|" * len(COLUMNS)]
    tex = [r"\begin{tabular}{l" + "c" * (len(COLUMNS) + 1) + "}", r"\toprule",
           "Method & n & " + " & ".join(c[1].replace("@", r"@").replace("%", r"\%") for c in COLUMNS) + r" \\",
           r"\midrule"]
    for i, k in enumerate(names):
        n = len(groups[k])
        row_md, row_tex = [], []
        for j, (_, _, pct, _) in enumerate(COLUMNS):
            mean, std = cells[i][j]
            s = _fmt(mean, std, pct, n)
            is_best = np.isclose(mean, best[j]) and len(names) > 1
            row_md.append(f"**{s}**" if is_best else s)
            t = s.replace("%", r"\%").replace("±", r"$\pm$")
            row_tex.append(rf"\textbf{{{t}}}" if is_best else t)
        label = METHOD_NAMES.get(k, k)
        md.append(f"| {label} | {n} | " + " | ".join(row_md) + " |")
        tex.append(f"{label} & {n} & " + " & ".join(row_tex) + r" \\")
    tex += [r"\bottomrule", r"\end{tabular}"]
    head = f"Split `{split}`; mean ± std over runs (seeds); best in bold.\n\n"
    return head + "\n".join(md) + "\n", "\n".join(tex) + "\n"

"""The ablation table (paper Table 2) from evaluated runs, as Markdown and LaTeX (command line:
:mod:`tactiskill.report`).

Every ``eval/metrics.json`` under the given directories is one run. Runs are grouped by their method
(the reward option) and by every other launch override except the seed and the bookkeeping ones
(:data:`IGNORED`: logging, Hydra, video, resume, the sweep file), read from the run's
``provenance.json`` or ``.hydra/overrides.yaml``; a group is one row, mean ± sample standard deviation
over its runs (seeds). The benchmark trains one policy per robot configuration: by default the
configurations of a seed (``robot=...``) are pooled into one run, weighted by their sequences. The
base alone is one row per base kind and base-relevant overrides; its evaluation is deterministic, so
identical results count once (n = distinct results; the return, which depends on the reward the run
was scored with, is left out of the comparison). The best value of each column is bold.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..provenance import read_overrides

METHOD_NAMES = {"replay": "PD replay (base)", "force": "Force-seeking replay (base)", "imitator": "Imitator (base)",
                "kinematic": "Kinematic Base", "no_bonus": "w/o bonus", "no_align": "w/o align",
                "no_safety": "w/o safety", "full": "TactiSkill (Full)"}
BASES = ("replay", "force", "imitator")  # the base kinds (rows of the base alone)
ORDER = ("replay", "force", "imitator", "kinematic", "no_bonus", "no_align", "no_safety", "full")
# (metric key, header, percent, higher is better, decimals)
COLUMNS = (("success_kin", "SR_kin", True, True, 1), ("success_tac", "SR_tac", True, True, 1),
           ("ote_t", "OTE-t (cm)", False, False, 2), ("ote_r", "OTE-r (deg)", False, False, 2),
           ("mpjpe", "MPJPE (cm)", False, False, 3), ("tip_err", "TipErr (cm)", False, False, 3),
           ("mtfe", "MTFE (N)", False, False, 2), ("contact_f1", "Contact F1", False, True, 3),
           ("peak_safe", "PeakSafe@3N", True, True, 1), ("safe_tac", "SafeTac@3N", True, True, 1),
           ("completed", "Completed", True, True, 1), ("mpjpe_ref", "MPJPE_ref (cm)", False, False, 3),
           ("tip_err_ref", "TipErr_ref (cm)", False, False, 3))
# launch overrides that do not change what a run learns or how it is scored (keys; a trailing "." is a prefix);
# the physics threads and the retargeting workers change the speed only (each world steps on its own)
IGNORED = ("seed", "hydra.", "logger", "logger.", "experiment.video", "experiment.checkpoint_every", "resume",
           "sweep", "task", "env.num_threads", "dataset.workers")
# overrides that change the policy but not the base alone
POLICY_ONLY = ("reward", "reward.", "algo", "algo.", "obs", "obs.", "experiment.")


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


def run_overrides(metrics_file: Path, m: dict) -> list[str]:
    """A run's launch overrides: those its ``eval/metrics.json`` (``m``, read from ``metrics_file``)
    records, else its directory's provenance or Hydra record (none: [])."""
    overrides = (m.get("provenance") or {}).get("overrides")
    return list(overrides) if overrides is not None else (read_overrides(Path(metrics_file).parent.parent) or [])


def latest_sweep(root: Path = Path("outputs")) -> Path:
    """The most recently modified multirun or sweep directory under ``root`` that holds evaluated runs."""
    cands = [d for pattern in ("multirun/*/*", "sweeps/*") for d in root.glob(pattern)
             if d.is_dir() and next(d.rglob("eval/metrics.json"), None) is not None]
    if not cands:
        raise FileNotFoundError(f"report: no evaluated multirun or sweep under {root}/multirun or {root}/sweeps; "
                                "name the runs: runs=[<dir>,...]")
    return max(cands, key=lambda d: d.stat().st_mtime)


def _key(override: str) -> str:
    return override.split("=", 1)[0].lstrip("+~")


def _matches(key: str, patterns) -> bool:
    return any(key == p or (p.endswith(".") and key.startswith(p)) for p in patterns)


def condition(overrides, drop=()) -> tuple[str, ...]:
    """The overrides that define a run's row: all but the ignored ones and those matching ``drop``."""
    return tuple(sorted(o for o in overrides if not _matches(_key(o), IGNORED) and not _matches(_key(o), drop)))


def collect(files, split: str, pool: bool = True) -> dict[tuple[str, tuple[str, ...]], list[dict]]:
    """Rows keyed by (method, condition): each policy's metrics under its reward option and its launch
    overrides (minus the seed and the reward option itself), each distinct base result under its kind.

    ``pool``: the robot configurations (``robot=inspire,inspire_left,inspire_bimanual``) of one seed make
    one run of the row, their metrics weighted by their evaluated sequences (the k-th run of a seed and
    configuration pools with the k-th of the others); its ``configs`` say which, with their sequences."""
    runs: dict[tuple, list[tuple[str, dict, int]]] = {}
    count: dict[tuple, int] = {}
    drop = ("robot",) if pool else ()
    for f in map(Path, files):
        m = json.loads(f.read_text())
        if split not in m.get("policy", {}):
            raise KeyError(f"report: {f} has no {split!r} split (has {sorted(m.get('policy', {}))})")
        overrides = run_overrides(f, m)
        robot, seed = str(m.get("robot", "inspire")), m.get("seed")
        parts = [("policy", (m["reward"], condition(overrides, ("reward",) + drop)))]
        if split in m.get("base", {}):
            parts.append(("base", (m.get("base_kind", "replay"), condition(overrides, POLICY_ONLY + ("base",) + drop))))
        for method, key in parts:
            k = count[(method, key, seed, robot)] = count.get((method, key, seed, robot), -1) + 1
            runs.setdefault((method, key, seed, k), []).append((robot, m[method][split], episodes(f, m, method, split)))
    groups: dict[tuple[str, tuple[str, ...]], list[dict]] = {}
    seen_base: dict[tuple, set] = {}
    for (method, key, _, _), configs in runs.items():
        run = _pool(configs)
        if method == "base":
            # deterministic: one result per distinct outcome; the return is the reward's sum, so the same base
            # under another reward (the kinematic baseline's) is the same result
            result = json.dumps({k: v for k, v in run.items() if k != "return"}, sort_keys=True)
            if result in seen_base.setdefault(key, set()):
                continue
            seen_base[key].add(result)
        groups.setdefault(key, []).append(run)
    return groups


def episode_rows(f: Path, split: str) -> list[dict]:
    """The rows of ``split`` in the ``episodes.csv`` beside a run's ``metrics.json`` (``f``); [] without one."""
    import csv

    path = Path(f).parent / "episodes.csv"
    if not path.is_file():
        return []
    with path.open() as fh:
        return [r for r in csv.DictReader(fh) if r.get("split") == split]


def episodes(f: Path, m: dict, method: str, split: str) -> int:
    """The sequences a run's split aggregate covers (``episodes``; older runs: their episodes.csv rows)."""
    if "episodes" in m[method][split]:
        return int(m[method][split]["episodes"])
    return sum(1 for r in episode_rows(f, split) if r.get("method") == method) or 1


def _pool(configs: list[tuple[str, dict, int]]) -> dict:
    """One run from its configurations' aggregates: each metric weighted by the configuration's sequences,
    summed in the configurations' name order (so a deterministic base pools to one result whatever the
    order its runs were found in)."""
    configs = sorted(configs, key=lambda c: c[0])
    if len(configs) == 1:
        robot, met, n = configs[0]
        return {**met, "episodes": n, "configs": {robot: n}}
    keys = [k for k in configs[0][1] if all(k in c[1] for c in configs) and k != "episodes"]
    total = sum(n for _, _, n in configs)
    run = {k: float(sum(n * met[k] for _, met, n in configs)) / total for k in keys}
    return {**run, "episodes": total, "configs": {robot: n for robot, _, n in configs}}


def _order(key):
    method, cond = key
    return (ORDER.index(method) if method in ORDER else len(ORDER), method, cond)


def table(groups) -> tuple[list, list[list[tuple[float, float]]]]:
    """Row keys in table order and per row, per column, (mean, sample std; nan for one run)."""
    keys = sorted(groups, key=_order)
    cells = []
    for k in keys:
        rows = groups[k]
        vals = [[r.get(c, float("nan")) for r in rows] for c, *_ in COLUMNS]  # older runs lack newer columns
        cells.append([(float(np.mean(v)), float(np.std(v, ddof=1)) if len(v) > 1 else float("nan")) for v in vals])
    return keys, cells


def label(key) -> str:
    method, cond = key
    name = METHOD_NAMES.get(method, method)
    return f"{name} [{', '.join(cond)}]" if cond else name


def _fmt(mean, std, pct, decimals, n):
    scale, unit = (100.0, "%") if pct else (1.0, "")
    s = f"{scale * mean:.{decimals}f}"
    if n > 1:
        s += f" ± {scale * std:.{decimals}f}"
    return s + unit


def _tex(s: str) -> str:
    """Text-mode LaTeX: the special characters escaped, ± as math."""
    s = s.replace("\\", r"\textbackslash{}")
    for ch in "&%$#_":
        s = s.replace(ch, "\\" + ch)
    return s.replace("±", r"$\pm$")


def render(groups, split: str) -> tuple[str, str]:
    keys, cells = table(groups)
    best = []
    for j, col in enumerate(COLUMNS):
        vals = [cells[i][j][0] for i in range(len(keys))]
        best.append(max(vals) if col[3] else min(vals))
    md = ["| Method | n | " + " | ".join(c[1] for c in COLUMNS) + " |", "|---|---|" + "---|" * len(COLUMNS)]
    tex = [r"\begin{tabular}{l" + "c" * (len(COLUMNS) + 1) + "}", r"\toprule",
           "Method & n & " + " & ".join(_tex(c[1]) for c in COLUMNS) + r" \\", r"\midrule"]
    for i, k in enumerate(keys):
        n = len(groups[k])
        row_md, row_tex = [], []
        for j, (_, _, pct, _, dec) in enumerate(COLUMNS):
            mean, std = cells[i][j]
            s = _fmt(mean, std, pct, dec, n)
            is_best = np.isclose(mean, best[j]) and len(keys) > 1
            row_md.append(f"**{s}**" if is_best else s)
            row_tex.append(rf"\textbf{{{_tex(s)}}}" if is_best else _tex(s))
        md.append(f"| {label(k)} | {n} | " + " | ".join(row_md) + " |")
        tex.append(f"{_tex(label(k))} & {n} & " + " & ".join(row_tex) + r" \\")
    tex += [r"\bottomrule", r"\end{tabular}"]
    head = (f"Split `{split}`; mean ± sample standard deviation (n - 1) over the runs (seeds) of a row; "
            "a base row counts its distinct results; best in bold.\n\n")
    sizes = {len(groups[k]) for k in keys if k[0] not in BASES}
    if len(sizes) > 1:
        head += (f"**Warning: the policy rows have unequal numbers of runs ({', '.join(map(str, sorted(sizes)))});** "
                 "compare rows over the same seeds.\n\n")
    head += _configurations(groups, keys)
    return head + "\n".join(md) + "\n" + intervals(keys, groups), "\n".join(tex) + "\n"


def _configurations(groups, keys) -> str:
    """What a pooled run holds (configuration: sequences), and a warning where runs hold different ones."""
    held = {tuple(sorted(r.get("configs", {}).items())) for k in keys for r in groups[k]}
    if not any(len(h) > 1 for h in held):
        return ""
    text = "Each run pools one seed's configurations, weighted by their sequences: " + "; ".join(
        ", ".join(f"{robot} ({n})" for robot, n in h) for h in sorted(held)) + ".\n\n"
    if len(held) > 1:
        text += "**Warning: the runs do not all cover the same configurations;** compare rows that do.\n\n"
    return text


def breakdown(groups, columns=("success_kin", "success_tac")) -> str:
    """A Markdown table of ``columns`` per row (mean ± sample std over its runs, n): with unpooled groups
    (``collect(..., pool=False)``), one row per configuration."""
    cols = [c for c in COLUMNS if c[0] in columns]
    keys = sorted(groups, key=_order)
    lines = ["| Method | sequences | n | " + " | ".join(c[1] for c in cols) + " |", "|---|---|---|" + "---|" * len(cols)]
    for k in keys:
        rows = groups[k]
        cells = []
        for c, _, pct, _, dec in cols:
            v = np.array([r.get(c, float("nan")) for r in rows], dtype=float)
            cells.append(_fmt(float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else float("nan"), pct, dec, len(v)))
        lines.append(f"| {label(k)} | {rows[0].get('episodes', '?')} | {len(rows)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def by_task(files, split: str, columns=("success_kin", "success_tac")) -> str:
    """Markdown tables, one per column, of each policy row's mean per task: a seed's episodes of that task
    over all its configurations, then mean ± sample std over the seeds (the task of a sequence: the
    ``task`` column of episodes.csv, or its id without the trailing ``_<number>``)."""
    per: dict[tuple, dict[tuple, dict[str, list]]] = {}  # row -> (seed, task) -> column -> values
    for f in map(Path, files):
        rows = [r for r in episode_rows(f, split) if r["method"] == "policy"]
        if not rows:
            continue
        m = json.loads(f.read_text())
        key = (m["reward"], condition(run_overrides(f, m), ("reward", "robot")))
        for r in rows:
            task = r.get("task") or r["sequence"].rsplit("_", 1)[0]
            cell = per.setdefault(key, {}).setdefault((m.get("seed"), task), {c: [] for c in columns})
            for c in columns:
                cell[c].append(float(r[c]))
    if not per:
        return ""
    tasks = sorted({t for rows in per.values() for _, t in rows})
    keys = sorted(per, key=_order)
    out = []
    for c, header, pct, _, dec in (col for col in COLUMNS if col[0] in columns):
        lines = [f"{header} per task (policy; mean ± std over seeds):", "", "| Method | " + " | ".join(tasks) + " |",
                 "|---|" + "---|" * len(tasks)]
        for k in keys:
            cells = []
            for t in tasks:
                v = np.array([np.mean(cell[c]) for (_, task), cell in per[k].items() if task == t])
                cells.append(_fmt(float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else float("nan"), pct, dec, len(v))
                             if len(v) else "–")
            lines.append(f"| {label(k)} | " + " | ".join(cells) + " |")
        out.append("\n".join(lines) + "\n")
    return "\n".join(out)


INTERVAL_COLUMNS = ("success_kin", "success_tac", "mtfe", "contact_f1", "peak_safe", "safe_tac")


def intervals(keys, groups) -> str:
    """95 % confidence intervals of the row means (Student t, n - 1 degrees of freedom, clipped to the
    metric's range: rates and F1 in [0, 1], MTFE >= 0) for the rows of two or more runs, as a Markdown
    table; empty when no row has two."""
    from scipy import stats

    cols = [c for c in COLUMNS if c[0] in INTERVAL_COLUMNS]
    lines = []
    for k in keys:
        rows = groups[k]
        if len(rows) < 2:
            continue
        cells = []
        for c, _, pct, _, dec in cols:
            v = np.array([r.get(c, float("nan")) for r in rows], dtype=float)
            half = stats.t.ppf(0.975, len(v) - 1) * v.std(ddof=1) / np.sqrt(len(v))
            lo, hi = max(v.mean() - half, 0.0), v.mean() + half  # clipped to the metric's range
            if pct or c == "contact_f1":
                hi = min(hi, 1.0)
            scale, unit = (100.0, "%") if pct else (1.0, "")
            cells.append(f"[{scale * lo:.{dec}f}, {scale * hi:.{dec}f}]{unit}")
        lines.append(f"| {label(k)} | {len(rows)} | " + " | ".join(cells) + " |")
    if not lines:
        return ""
    head = ["", "95 % confidence interval of each mean (Student t, n - 1 degrees of freedom; clipped to the metric's "
            "range):", "",
            "| Method | n | " + " | ".join(c[1] for c in cols) + " |", "|---|---|" + "---|" * len(cols)]
    return "\n".join(head + lines) + "\n"

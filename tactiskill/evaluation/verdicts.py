"""A verdict per claim of the paper's Table 2 (the ablation), decided by an interval over seeds.

The claims are the table's bold cells: the row in bold on a column is claimed to beat every other row on
it (Full on SR_kin, SR_tac, OTE-t, OTE-r, TipErr, Contact F1, PeakSafe@3N and SafeTac@3N; w/o Safety on
MPJPE and MTFE): 40 orderings, each (column, the claimed better row, the other row) with the paper's
values.

A claim is decided on the seeds both rows ran (``seed``; paired: seed s of one row against seed s of the
other), per robot configuration and over all of them (a seed counts there only where both rows ran every
configuration of the study, its metrics pooled over them weighted by their sequences, as the report
pools). Per seed, the claimed row's advantage: ``A - B`` for a higher-is-better column, ``B - A`` for a
lower-is-better one, so that a positive advantage is the paper's ordering. Over the n seeds, its mean and
the 95 % Student-t interval (n - 1 degrees of freedom). The verdict: **holds** where the interval lies
above 0, **reversed** where it lies below, **no measurable difference** where it holds 0, and none with
fewer than three seeds (the interval of two is too wide to mean anything, and a claim holds only over
three seeds or more).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .report import COLUMNS, METHOD_NAMES, condition, episodes, run_overrides

PAPER_ROWS = ("kinematic", "no_bonus", "no_align", "no_safety", "full")
# Table 2 of the paper, per row: SR_kin, SR_tac, OTE-t, OTE-r, MPJPE, TipErr, MTFE, Contact F1, PeakSafe, SafeTac
PAPER_COLUMNS = ("success_kin", "success_tac", "ote_t", "ote_r", "mpjpe", "tip_err", "mtfe", "contact_f1", "peak_safe",
                 "safe_tac")
PAPER = {"kinematic": (0.7291, 0.3935, 1.1947, 7.4509, 5.0990, 5.1833, 0.1491, 0.5569, 0.6366, 0.3584),
         "no_bonus": (0.7687, 0.4193, 1.2031, 8.2507, 5.1743, 5.1746, 0.1529, 0.5425, 0.5700, 0.3568),
         "no_align": (0.7637, 0.4220, 1.0828, 6.9556, 5.2308, 5.2643, 0.1412, 0.5134, 0.5988, 0.3441),
         "no_safety": (0.7705, 0.4124, 1.0265, 6.3860, 5.0327, 5.2398, 0.0921, 0.5686, 0.6870, 0.3872),
         "full": (0.8195, 0.6464, 0.9577, 6.1974, 5.0915, 5.0793, 0.1236, 0.7384, 0.7280, 0.5357)}
SPEC = {c: (header, pct, higher, dec) for c, header, pct, higher, dec in COLUMNS}
MIN_SEEDS = 3
CONFIG_NAMES = {"inspire": "RH", "inspire_left": "LH", "inspire_bimanual": "BiH"}


def paper_claims() -> list[tuple[str, str, str]]:
    """(column, better row, other row) for every bold cell of Table 2 against each other row."""
    out = []
    for j, c in enumerate(PAPER_COLUMNS):
        vals = {r: PAPER[r][j] for r in PAPER_ROWS}
        best = (max if SPEC[c][2] else min)(vals, key=vals.get)
        out += [(c, best, r) for r in PAPER_ROWS if r != best]
    return out


def advantage(column: str, a: float, b: float) -> float:
    """How much ``a`` beats ``b`` on ``column`` (positive: better; the column's direction)."""
    return (a - b) if SPEC[column][2] else (b - a)


def per_seed(files, split: str) -> dict[tuple, dict[tuple, dict[str, tuple[dict, int]]]]:
    """Policy metrics of ``split`` per row, seed and configuration:
    ``{(reward, condition): {(seed, k): {robot: (metrics, sequences)}}}`` (k: the k-th run of that seed and
    configuration among ``files``, 0 unless two sweeps are reported together; it pairs with the other row's k-th)."""
    out: dict = {}
    for f in map(Path, files):
        m = json.loads(f.read_text())
        if split not in m.get("policy", {}):
            raise KeyError(f"verdicts: {f} has no {split!r} split (has {sorted(m.get('policy', {}))})")
        key = (m["reward"], condition(run_overrides(f, m), ("reward", "robot")))
        robot, seed = str(m.get("robot", "inspire")), m.get("seed")
        row = out.setdefault(key, {})
        k = 0
        while robot in row.get((seed, k), {}):
            k += 1
        row.setdefault((seed, k), {})[robot] = (m["policy"][split], episodes(f, m, "policy", split))
    return out


def _scope_value(runs: dict[str, tuple[dict, int]], column: str, robots) -> float:
    vals = [(runs[r][0][column], runs[r][1]) for r in robots]
    return float(sum(v * n for v, n in vals) / sum(n for _, n in vals))


def decide(adv: np.ndarray) -> tuple[str, float, float, float]:
    """(verdict, mean, low, high) of the per-seed advantages (interval: Student t, 95 %)."""
    from scipy import stats

    n = len(adv)
    if n == 0:
        return "no seeds in common", float("nan"), float("nan"), float("nan")
    mean = float(adv.mean())
    if n < 2:
        return f"no verdict (n = {n})", mean, float("nan"), float("nan")
    half = float(stats.t.ppf(0.975, n - 1) * adv.std(ddof=1) / np.sqrt(n))
    lo, hi = mean - half, mean + half
    if n < MIN_SEEDS:
        return f"no verdict (n = {n})", mean, lo, hi
    if lo > 0:
        return "holds", mean, lo, hi
    if hi < 0:
        return "reversed", mean, lo, hi
    return "no measurable difference", mean, lo, hi


def verdicts(files, split: str, cond: tuple[str, ...] = ()) -> list[dict]:
    """One entry per claim and scope (``all`` and each configuration): the seeds used, the advantages, the verdict."""
    data = per_seed(files, split)
    order = list(CONFIG_NAMES)
    robots = sorted({r for row in data.values() for seeds in row.values() for r in seeds},
                    key=lambda r: (order.index(r) if r in order else len(order), r))
    out = []
    for column, better, other in paper_claims():
        a, b = data.get((better, cond), {}), data.get((other, cond), {})
        for scope in ["all", *robots]:
            need = robots if scope == "all" else [scope]
            seeds = sorted((s for s in set(a) & set(b) if all(r in a[s] and r in b[s] for r in need)), key=str)
            adv = np.array([advantage(column, _scope_value(a[s], column, need), _scope_value(b[s], column, need))
                            for s in seeds], dtype=float)
            verdict, mean, lo, hi = decide(adv)
            j = PAPER_COLUMNS.index(column)
            out.append({"column": column, "better": better, "other": other, "scope": scope, "seeds": seeds,
                        "advantage": adv.tolist(), "verdict": verdict, "mean": mean, "low": lo, "high": hi,
                        "paper": advantage(column, PAPER[better][j], PAPER[other][j])})
    return out


def _num(x: float, pct: bool, dec: int) -> str:
    return "–" if not np.isfinite(x) else f"{(100.0 if pct else 1.0) * x:+.{dec}f}"


def render(entries: list[dict]) -> str:
    """A Markdown table: one line per claim, one column per scope (verdict, mean advantage and interval, n)."""
    if not entries:
        return ""
    scopes = list(dict.fromkeys(e["scope"] for e in entries))
    names = ["all configurations" if s == "all" else CONFIG_NAMES.get(s, s) for s in scopes]
    lines = ["Verdicts on the paper's Table 2 (each bold cell against each other row; advantage of the claimed row in "
             "the column's direction, positive as the paper; mean and 95 % Student-t interval over the seeds both rows "
             f"ran, paired by seed; a verdict needs {MIN_SEEDS} seeds):", "",
             "| Claim | paper | " + " | ".join(names) + " |", "|---|---|" + "---|" * len(scopes)]
    by_claim: dict[tuple, dict[str, dict]] = {}
    for e in entries:
        by_claim.setdefault((e["column"], e["better"], e["other"]), {})[e["scope"]] = e
    counts: dict[str, dict[str, int]] = {s: {} for s in scopes}
    for (column, better, other), cells in by_claim.items():
        header, pct, higher, dec = SPEC[column]
        unit = " pp" if pct else ""
        claim = f"{header}: {METHOD_NAMES[better]} {'>' if higher else '<'} {METHOD_NAMES[other]}"
        row = []
        for s in scopes:
            e = cells[s]
            counts[s][e["verdict"]] = counts[s].get(e["verdict"], 0) + 1
            n = len(e["seeds"])
            if not n:
                row.append("–")
                continue
            interval = f" [{_num(e['low'], pct, dec)}, {_num(e['high'], pct, dec)}]" if n > 1 else ""
            figure = f"{_num(e['mean'], pct, dec)}{interval}{unit}, n {n}"
            row.append(f"**{e['verdict']}**: {figure}" if n >= MIN_SEEDS else f"({figure})")
        paper = cells[scopes[0]]["paper"]
        lines.append(f"| {claim} | {_num(paper, pct, dec)}{unit} | " + " | ".join(row) + " |")
    tally = "; ".join(f"{name}: " + ", ".join(f"{v} {k}" for v, k in sorted(counts[s].items(), key=lambda kv: (-kv[1], kv[0])))
                      for s, name in zip(scopes, names))
    decided = ", ".join(f"{name} {sum(k for v, k in counts[s].items() if v in ('holds', 'reversed'))}"
                        for s, name in zip(scopes, names))
    return "\n".join(lines) + (f"\n\nA cell in parentheses has fewer than {MIN_SEEDS} seeds: no verdict. Orderings per "
                                f"verdict, {tally}. Where no row truly differs, each ordering is still decided (holds or "
                                f"reversed) with probability 5 %: about {0.05 * len(by_claim):.0f} of {len(by_claim)} per "
                                f"configuration by chance alone (decided here: {decided}).\n")

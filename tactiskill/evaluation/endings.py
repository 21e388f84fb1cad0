"""How the evaluated episodes end, and what each policy does with its own base's completions.

Two Markdown tables from the runs' ``eval/episodes.csv``, one line per row of the ablation table and robot
configuration, mean ± sample standard deviation over the seeds:

* **ends**: the share of the episodes that complete and of those that end on each termination cause (the
  object's position or rotation, a fingertip off its reference), and the mean peak force error (MaxErr, N);
  a base row counts its distinct results (its evaluation is deterministic);
* **against its base**: of the sequences the run's own base completes (every run evaluates its base on the
  same sequences), how many the policy keeps and loses, how many it completes that the base does not, and
  which sequences every seed loses or gains; the policy's MTFE and OTE-t minus its base's on the frames
  both executed (``matched`` in ``eval/metrics.json``: a difference of the same frames, not of episodes of
  different lengths); and Δreturn, the policy's return summed over the sequences relative to its base's (the
  run's own reward, which the policy was trained on: does it beat its base at its own objective?).

A policy that only rides its base keeps everything and gains nothing; a reward term that moves the policy
off a base it does not improve shows as losses.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .report import METHOD_NAMES, POLICY_ONLY, _fmt, _order, condition, episode_rows, run_overrides

CAUSE_NAMES = {"none": "completed", "object_pos": "object position", "object_rot": "object rotation", "tip": "fingertip"}


def _episodes(f: Path, split: str) -> dict[str, dict[str, dict]]:
    """method -> sequence -> {completed, cause, max_err, return} of one run's split (empty without episodes.csv)."""
    out: dict[str, dict[str, dict]] = {}
    for r in episode_rows(f, split):
        values = {}
        for field in ("completed", "max_err", "return"):
            try:
                values[field] = float(r[field])
            except (KeyError, TypeError, ValueError):
                raise ValueError(f"report: {f.parent / 'episodes.csv'}: the row of {r.get('sequence', '?')!r} has no "
                                 f"number in its {field!r} field ({r.get(field)!r})") from None
        out.setdefault(r["method"], {})[r["sequence"]] = {
            "completed": values["completed"] > 0.5, "cause": r.get("cause") or "none", "max_err": values["max_err"],
            "return": values["return"]}
    return out


def collect_episodes(files, split: str) -> tuple[dict, dict]:
    """(ends, against): ``ends`` maps (method, condition, robot) to one episode dict per run (the base's
    distinct results only); ``against`` maps the policy rows' (method, condition, robot) to (base, policy,
    matched) per run: the two episode dicts and the split's ``matched`` metrics (None where the run has none)."""
    ends: dict[tuple, list[dict]] = {}
    against: dict[tuple, list[tuple[dict, dict, dict | None]]] = {}
    seen: dict[tuple, set] = {}
    for f in map(Path, files):
        m = json.loads(f.read_text())
        eps = _episodes(f, split)
        if not eps:
            continue
        overrides, robot = run_overrides(f, m), str(m.get("robot", "inspire"))
        policy = (m["reward"], condition(overrides, ("reward", "robot")), robot)
        base = (m.get("base_kind", "replay"), condition(overrides, POLICY_ONLY + ("base", "robot")), robot)
        if "policy" in eps:
            ends.setdefault(policy, []).append(eps["policy"])
            if "base" in eps:
                against.setdefault(policy, []).append((eps["base"], eps["policy"], (m.get("matched") or {}).get(split)))
        if "base" in eps:
            result = json.dumps(eps["base"], sort_keys=True)
            if result not in seen.setdefault(base, set()):
                seen[base].add(result)
                ends.setdefault(base, []).append(eps["base"])
    return ends, against


def _label(key) -> str:
    method, cond, robot = key
    name = METHOD_NAMES.get(method, method)
    return f"{name} [{', '.join((*cond, f'robot={robot}'))}]"


def _sort(key):
    return (key[2], _order(key[:2]))


def _cell(values, pct: bool, dec: int) -> str:
    v = np.asarray(values, dtype=float)
    return _fmt(float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else float("nan"), pct, dec, len(v))


def _signed(values) -> str:
    v = np.asarray(values, dtype=float)
    return f"{v.mean():+.2f}" + (f" ± {v.std(ddof=1):.2f}" if len(v) > 1 else "")


def render_ends(ends: dict) -> str:
    causes = sorted({e["cause"] for runs in ends.values() for run in runs for e in run.values()},
                    key=lambda c: (c != "none", c))
    lines = ["How the episodes end (share of the sequences; mean ± std over the seeds), and the mean peak force "
             "error:", "", "| Method | n | sequences | " + " | ".join(CAUSE_NAMES.get(c, c) for c in causes)
             + " | MaxErr (N) |", "|---|---|---|" + "---|" * (len(causes) + 1)]
    for key in sorted(ends, key=_sort):
        runs = ends[key]
        cells = [_cell([sum(e["cause"] == c for e in run.values()) / len(run) for run in runs], True, 1) for c in causes]
        cells.append(_cell([np.mean([e["max_err"] for e in run.values()]) for run in runs], False, 2))
        lines.append(f"| {_label(key)} | {len(runs)} | {len(runs[0])} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def render_against(against: dict) -> str:
    lines = ["Against its base (sequences the run's base completes, and what the policy does with them; mean ± "
             "std over the seeds; ΔMTFE, ΔOTE-t: the policy's minus its base's on the frames both executed; Δreturn: "
             "the policy's return over the sequences relative to its base's, under the run's reward):", "",
             "| Method | n | base completes | kept | lost | gained | ΔMTFE (N) | ΔOTE-t (cm) | Δreturn | lost in every "
             "seed | gained in every seed |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for key in sorted(against, key=_sort):
        counts, deltas, gains, lost_all, gained_all = [], [], [], None, None
        for base, policy, matched in against[key]:
            b = {s for s, e in base.items() if e["completed"]}
            p = {s for s, e in policy.items() if e["completed"]}
            counts.append((len(b), len(b & p), len(b - p), len(p - b)))
            gains.append(100 * (sum(e["return"] for e in policy.values()) / sum(e["return"] for e in base.values()) - 1))
            if matched:
                deltas.append([matched["policy"][c] - matched["base"][c] for c in ("mtfe", "ote_t")])
            lost_all = (b - p) if lost_all is None else lost_all & (b - p)
            gained_all = (p - b) if gained_all is None else gained_all & (p - b)
        c = np.array(counts, dtype=float)
        cells = [_cell(c[:, j], False, 1) for j in range(4)]
        cells += [_signed(d) for d in zip(*deltas)] if deltas else ["–", "–"]
        cells.append(_signed(gains) + " %")
        names = [", ".join(sorted(s)) or "–" for s in (lost_all, gained_all)]
        lines.append(f"| {_label(key)} | {len(c)} | " + " | ".join(cells + names) + " |")
    return "\n".join(lines) + "\n"


def endings(files, split: str) -> str:
    """Both tables as Markdown; empty when no run has an episodes.csv for ``split``."""
    ends, against = collect_episodes(files, split)
    if not ends:
        return ""
    return render_ends(ends) + ("\n" + render_against(against) if against else "")

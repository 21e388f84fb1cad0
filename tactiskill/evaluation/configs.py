"""Whether a report's rows are what their labels say: the runs of one row (one reward, the same launch overrides
but the seed, one robot configuration) should share their config. A row that mixes launches of different
settings (a default that changed between two launches, an archive mixed with a superseded generation) is named
with the options its runs differ in, from each run's saved ``config.yaml`` migrated to today's schema; the seed,
the provenance and the bookkeeping options (:data:`~tactiskill.evaluation.report.IGNORED`) are left out."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

from omegaconf import OmegaConf

from ..migrate import migrate_config
from .report import IGNORED, METHOD_NAMES, _matches, condition, run_overrides

SKIP = IGNORED + ("provenance.",)


def _leaves(d: dict, prefix: str = "") -> dict[str, str]:
    out: dict[str, str] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_leaves(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = json.dumps(v, sort_keys=True)
    return out


def config_leaves(run: Path) -> dict[str, str]:
    """A run's saved config, migrated, as option -> value (JSON), without the options the comparison skips."""
    saved = OmegaConf.to_container(OmegaConf.load(run / "config.yaml"))
    return {k: v for k, v in _leaves(migrate_config(saved)).items() if not _matches(k, SKIP)}


def mismatches(files) -> str:
    """A Markdown warning naming, per row and configuration, the options its runs differ in ("" when every row's
    runs share their config; runs without a ``config.yaml`` are not compared)."""
    rows: dict[tuple, list[dict[str, str]]] = {}
    unread = []
    for f in map(Path, files):
        run = f.parent.parent
        if not (run / "config.yaml").is_file():
            continue
        m = json.loads(f.read_text())
        key = (m["reward"], condition(run_overrides(f, m), ("reward", "robot")), str(m.get("robot", "inspire")))
        try:
            rows.setdefault(key, []).append(config_leaves(run))
        except ValueError as e:  # a config the migration refuses (an option removed since)
            unread.append(f"{run}: {e}")
    lines = []
    for (reward, cond, robot), configs in sorted(rows.items()):
        keys = sorted(set().union(*configs))
        differ = [k for k in keys if len({c.get(k, "(absent)") for c in configs}) > 1]
        if not differ:
            continue
        label = METHOD_NAMES.get(reward, reward) + f" [{', '.join(cond + (f'robot={robot}',))}]"
        parts = []
        for k in differ:
            counts = Counter(c.get(k, "(absent)") for c in configs)
            parts.append(f"`{k}` ({', '.join(f'{v}: {n}' for v, n in sorted(counts.items()))})")
        lines.append(f"- {label}, {len(configs)} runs: {'; '.join(parts)}")
    if not lines and not unread:
        return ""
    out = ""
    if lines:
        out += ("**Warning: the runs of a row differ in their configs beyond the seed** (value: runs); its mean "
                "mixes settings:\n\n" + "\n".join(lines) + "\n")
    if unread:
        out += "\nConfigs not compared (their migration refuses them):\n\n" + "\n".join(f"- {u}" for u in unread) + "\n"
    return out

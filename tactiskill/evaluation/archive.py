"""Archive a sweep's evaluated runs: the small files a report, a relaunched sweep and a reader need, copied
into a folder kept under version control (the ablation study's ``docs/results/ablation/runs/``).

Per run (a sub-directory with ``eval/metrics.json``): ``config.yaml``, ``provenance.json``, ``timing.json``,
``inputs.json``, ``eval/{metrics.json,episodes.csv,summary.md}``, the learning curves and how the training
episodes end (``logs/csv/scalars/reward/total.csv``, ``episode/success_rate.csv``, ``episode/frame_mean.csv``,
``episode/fail_*.csv``), the tactile reward terms and the residual's size (``reward/{guidance,alignment,safety}``,
``train/{loss_residual_l2,residual_std}``) and, for the rewards named in ``figures``, each rendered frame strip
(``eval/frames_<sequence>.png``) with that sequence's force plot (``eval/plots/forces_<sequence>.png``).
Files the run lacks are left out; nothing in the archive is deleted. Every file is written atomically.

A run already in the archive with another ``provenance.json`` (another launch of the same name) is refused,
named, and left as it is; a run whose ``provenance.json`` equals one under a ``skip`` folder (a superseded run
still in the sweep) is skipped.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from ..io import atomic_path

RUN_FILES = ("config.yaml", "provenance.json", "timing.json", "inputs.json",
             "eval/metrics.json", "eval/episodes.csv", "eval/summary.md")
CURVES = ("reward/total", "episode/success_rate", "episode/frame_mean", "episode/fail_*", "reward/guidance",
          "reward/alignment", "reward/safety", "train/loss_residual_l2", "train/residual_std")
REQUIRED = ("config.yaml", "provenance.json", "eval/metrics.json")


@dataclass
class Archived:
    """What :func:`archive_runs` did, run directory names per outcome."""

    added: list[str] = field(default_factory=list)
    refreshed: list[str] = field(default_factory=list)  # already archived, the same launch: files copied again
    skipped: list[str] = field(default_factory=list)  # superseded (its provenance under a skip folder)
    refused: list[str] = field(default_factory=list)  # another launch of that name is archived


def _provenances(skip) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = {}
    for folder in map(Path, skip or ()):
        if not folder.is_dir():
            raise FileNotFoundError(f"archive: skip folder {folder} does not exist")
        for p in folder.rglob("provenance.json"):
            out.setdefault(p.parent.name, []).append(p.read_bytes())
    return out


def run_files(run: Path, figures=("full", "kinematic")) -> list[str]:
    """The paths, relative to ``run``, that the archive keeps of it (those that exist)."""
    missing = [f for f in REQUIRED if not (run / f).is_file()]
    if missing:
        raise FileNotFoundError(f"archive: {run} lacks {', '.join(missing)}")
    files = [f for f in RUN_FILES if (run / f).is_file()]
    scalars = run / "logs" / "csv" / "scalars"
    for c in CURVES:
        files += sorted(str(p.relative_to(run)) for p in scalars.glob(f"{c}.csv"))
    try:
        reward = json.loads((run / "eval" / "metrics.json").read_text())["reward"]
    except (json.JSONDecodeError, KeyError) as e:
        raise ValueError(f"archive: {run / 'eval' / 'metrics.json'}: no readable 'reward' ({e})") from e
    if reward in figures:
        for strip in sorted((run / "eval").glob("frames_*.png")):
            files.append(str(strip.relative_to(run)))
            plot = run / "eval" / "plots" / f"forces_{strip.stem.removeprefix('frames_')}.png"
            if plot.is_file():
                files.append(str(plot.relative_to(run)))
    return files


def _copy(src: Path, dst: Path) -> None:
    with atomic_path(dst) as tmp:
        shutil.copyfile(src, tmp)


def archive_runs(src: Path, dst: Path, skip=(), figures=("full", "kinematic"), log=print) -> Archived:
    """Copy each evaluated run under ``src`` into ``dst`` (see the module's docstring)."""
    src, dst = Path(src), Path(dst)
    runs = sorted(p.parent.parent for p in src.glob("*/eval/metrics.json"))
    if not runs:
        raise FileNotFoundError(f"archive: no evaluated run (<run>/eval/metrics.json) under {src}")
    superseded = _provenances(skip)
    done = Archived()
    for run in runs:
        name, prov = run.name, (run / "provenance.json")
        files = run_files(run, figures)
        if prov.read_bytes() in superseded.get(name, []):
            done.skipped.append(name)
            log(f"archive: {name}: superseded (its provenance.json is under a skip folder); skipped")
            continue
        held = dst / name / "provenance.json"
        if held.is_file() and held.read_bytes() != prov.read_bytes():
            done.refused.append(name)
            log(f"archive: {name}: refused: {dst / name} holds another launch of that name (its provenance.json "
                f"differs); move one of them (e.g. to a superseded folder) and archive again")
            continue
        new = not held.is_file()
        for f in files:
            _copy(run / f, dst / name / f)
        (done.added if new else done.refreshed).append(name)
        log(f"archive: {name}: {'added' if new else 'refreshed'} ({len(files)} files)")
    log(f"archive: {len(done.added)} added, {len(done.refreshed)} refreshed, {len(done.skipped)} superseded, "
        f"{len(done.refused)} refused, into {dst}")
    return done

"""The ablation table (paper Table 2) from evaluated runs (the library is :mod:`tactiskill.evaluation.report`).

    python -m tactiskill.report [runs=[<run or multirun dir>,...]] [split=eval] [out=<report dir>]

Without ``runs`` it reports the most recently modified multirun or sweep directory under ``outputs/``.
After the table, a warning naming the options in which a row's runs differ, if any
(:mod:`tactiskill.evaluation.configs`), a verdict per claim of the paper's Table 2 (:mod:`tactiskill.evaluation.verdicts`), the
per-task success, and how the episodes end against each run's own base (:mod:`tactiskill.evaluation.endings`). Runs
that logged CSV curves (``logger=csv``) add the learning-curve table (does a row still learn at the end of
its budget? :mod:`tactiskill.evaluation.curves`), the tactile terms' and the residual's first and last quarter, and
with ``out`` the figure ``learning_curves.png``.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from .cli import arg, run

from .evaluation.configs import mismatches
from .evaluation.curves import figure, late_rise, terms
from .evaluation.endings import endings
from .evaluation.report import breakdown, by_task, collect, find_runs, latest_sweep, render
from .evaluation.verdicts import render as render_verdicts
from .evaluation.verdicts import verdicts
from .io import atomic_write_text


@dataclass
class ReportArgs:
    runs: list[Path] | None = arg("run directories or multirun/sweep directories, e.g. runs=[a,b]; quote a name with "
                                  "commas, runs=['reward=full,seed=0'] (null: the latest under outputs/multirun or "
                                  "outputs/sweeps)", None)
    split: str = arg("the evaluated split to tabulate (the benchmark, dataset=bench: train; its held-out: eval)", "eval")
    pool: bool = arg("pool a seed's robot configurations (robot=...) into one run, weighted by their sequences", True)
    out: Path | None = arg("folder for report.md and report.tex (null: print only)", None)


def _report(a: ReportArgs) -> int:
    runs = a.runs
    if not runs:
        runs = [latest_sweep()]
        print(f"report: the latest sweep, {runs[0]}")
    files = find_runs(runs)
    groups = collect(files, a.split, pool=a.pool)
    md, tex = render(groups, a.split)
    mixed = mismatches(files)
    if mixed:
        md += "\n" + mixed
    if a.pool and any(len(r["configs"]) > 1 for rows in groups.values() for r in rows):
        md += "\nPer configuration (SR over the runs of each):\n\n" + breakdown(collect(files, a.split, pool=False))
    md += "\n" + render_verdicts(verdicts(files, a.split))
    tasks = by_task(files, a.split)
    if tasks:
        md += "\n" + tasks
    ends = endings(files, a.split)
    if ends:
        md += "\n" + ends
    curves = late_rise(files)
    if curves:
        md += "\n" + curves
    learned = terms(files)
    if learned:
        md += "\n" + learned
    print(md)
    if a.out:
        atomic_write_text(a.out / "report.md", md)
        atomic_write_text(a.out / "report.tex", tex)
        print(f"wrote {a.out / 'report.md'} and {a.out / 'report.tex'}")
        if curves:
            print(f"wrote {figure(files, a.out / 'learning_curves.png')}")
    return 0


def main(argv=None) -> int:
    return run("python -m tactiskill.report", __doc__, {None: (ReportArgs, _report, "the ablation table")}, argv)


if __name__ == "__main__":
    sys.exit(main())

"""Archive a sweep's evaluated runs (the library is :mod:`tactiskill.evaluation.archive`).

    python -m tactiskill.archive src=<sweep dir> dst=<archive dir> [skip=[<superseded dir>,...]]

Copies each evaluated run's small files (config, provenance, evaluation, learning curves; for Full and the
kinematic baseline the frame strips and their force plots) into ``dst``, atomically, deleting nothing. A run
already archived from another launch is refused by name; one whose provenance is under a ``skip`` folder is
skipped. Exit code 1 when a run was refused.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from .cli import arg, run
from .evaluation.archive import archive_runs


@dataclass
class ArchiveArgs:
    src: Path = arg("the sweep (or multirun) directory whose sub-directories are runs")
    dst: Path = arg("the archive folder (one sub-directory per run, named as in the sweep)")
    skip: list[Path] | None = arg("folders of superseded runs: a run whose provenance.json is one of theirs is "
                                  "skipped", None)
    figures: list[str] | None = arg("rewards whose frame strips and force plots are kept (null: full, kinematic)", None)


def _archive(a: ArchiveArgs) -> int:
    done = archive_runs(a.src, a.dst, a.skip or (), tuple(a.figures or ("full", "kinematic")))
    return 1 if done.refused else 0


def main(argv=None) -> int:
    return run("python -m tactiskill.archive", __doc__, {None: (ArchiveArgs, _archive, "archive a sweep's runs")}, argv)


if __name__ == "__main__":
    sys.exit(main())

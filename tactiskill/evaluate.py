"""Evaluate a trained run from the command line (the library is :mod:`tactiskill.evaluation.evaluate`).

    python -m tactiskill.evaluate run=<run dir> [splits=eval,train] [video=true] [base=true]
    python -m tactiskill.evaluate checkpoint=<policy.pt> [out=<dir>]
"""

from __future__ import annotations

import logging
import sys
from dataclasses import dataclass
from pathlib import Path

from omegaconf import OmegaConf

from . import checkpoint as C
from .cli import arg, run
from .evaluation.evaluate import evaluate_run


@dataclass
class EvaluateArgs:
    run: Path | None = arg("a run directory (its policy.pt)", None)
    checkpoint: Path | None = arg("a policy.pt (instead of run=)", None)
    splits: list[str] | None = arg("splits to evaluate (null: the run's experiment.eval_splits)", None)
    video: bool | None = arg("render a rollout video (null: the run's experiment.video)", None)
    base: bool = arg("also evaluate the base alone", True)
    out: Path | None = arg("output folder (null: <run>/eval)", None)


def _evaluate(a: EvaluateArgs) -> int:
    logging.basicConfig(level=logging.INFO, format="[%(asctime)s][%(name)s] %(message)s")
    if a.run is None and a.checkpoint is None:
        print("error: evaluate: give run=<run dir> or checkpoint=<policy.pt>", file=sys.stderr)
        return 2
    path = a.checkpoint or a.run
    export = C.load_export(path)
    cfg = OmegaConf.create(export["config"])
    run_dir = path if path.is_dir() else path.parent
    evaluate_run(cfg, run_dir, splits=a.splits, video=a.video, with_base=a.base, out_dir=a.out)
    return 0


def main(argv=None) -> int:
    return run("python -m tactiskill.evaluate", __doc__, {None: (EvaluateArgs, _evaluate, "evaluate a run")}, argv)


if __name__ == "__main__":
    sys.exit(main())

"""``python -m tactiskill``: the Hydra entry point (config in ``conf/``).

task=train (default): train (PPO, residual over the configured base, or stage 1 with algo=imitator),
export the policy, evaluate it and its base on ``experiment.eval_splits``. ``resume=<run dir>``
continues that run from its last checkpoint with its saved config. task=demo: a physics demo.
"""

from __future__ import annotations

import json
import logging
import os
import re
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from .config import CONF_DIR
from .io import atomic_write_text
from .migrate import migrate_config
from .provenance import write_provenance
from .rundir import claim, held
from .timing import begin_job, phase, summary as timing_summary

TASKS = ("train", "demo")
log = logging.getLogger("tactiskill")


def _on_resume(resume, fresh, resumed=None):
    """``${tactiskill.run_dir:${resume},<fresh>[,<resumed>]}``: ``fresh`` for a new run; on resume,
    ``resumed`` (default: the resumed run's directory). hydra.run.dir and output_subdir use it, so a
    resumed process logs into its run (not a new, empty directory) and keeps the run's own .hydra/."""
    if not resume:
        return fresh
    return resume if resumed is None else resumed


def _output_subdir(resume, run_dir) -> str:
    """Hydra's record of this launch: ``.hydra`` for a new run, ``.hydra_resume`` for a resume, and
    ``.hydra_refused`` for a new run into a directory that already holds one (refused in ``main``), so
    that the refused launch cannot overwrite the run's own ``.hydra/``."""
    if resume:
        return ".hydra_resume"
    return ".hydra_refused" if held(Path(str(run_dir))) else ".hydra"


OmegaConf.register_new_resolver("tactiskill.run_dir", _on_resume, replace=True)
OmegaConf.register_new_resolver("tactiskill.output_subdir", _output_subdir, replace=True)


def _save_config(run_dir: Path, cfg: DictConfig, prov: dict | None) -> None:
    """``<run>/config.yaml``: the resolved config and, under ``provenance``, where the run came from (not
    part of the config: a resume reads it back without it)."""
    text = OmegaConf.to_yaml(cfg, resolve=True)
    if prov is not None:
        text += OmegaConf.to_yaml(OmegaConf.create({"provenance": prov}))
    atomic_write_text(run_dir / "config.yaml", text)


def _resume_config(run_dir: Path, overrides=()) -> DictConfig:
    """The run's saved config with the command line's value overrides on top (``experiment.total_frames=...``
    to train longer); a config-group choice (``reward=...``) cannot change under a resumed run."""
    saved = run_dir / "config.yaml"
    if not saved.is_file():
        raise FileNotFoundError(f"resume: {saved} does not exist (is {run_dir} a tactiskill run directory?)")
    saved_cfg = OmegaConf.to_container(OmegaConf.load(saved))
    saved_cfg.pop("provenance", None)
    cfg = OmegaConf.create(migrate_config(saved_cfg))
    from hydra.core.override_parser.overrides_parser import OverridesParser

    groups = set(HydraConfig.get().runtime.choices) if HydraConfig.initialized() else set()
    for ov in OverridesParser.create().parse_overrides([o for o in overrides if not o.startswith("resume=")]):
        key = ov.key_or_group
        if key in groups or key.startswith("hydra"):
            raise ValueError(f"resume: {ov.input_line!r} chooses a config group; a resumed run keeps its own "
                             f"({key}={OmegaConf.select(cfg, key + '.name', default='?')}); start a new run instead")
        if OmegaConf.select(cfg, key, default="__missing__") == "__missing__":
            raise KeyError(f"resume: {ov.input_line!r}: the run's config has no key {key!r}")
        OmegaConf.update(cfg, key, ov.value(), merge=False)
        log.info("resume: %s", ov.input_line)
    cfg.resume = str(run_dir)
    return cfg


# what a relaunched sweep may change in a run's config: the speed and the logging, not what it learns
RELAUNCH_FREE = ("logger", "env.num_threads", "dataset.workers", "resume")


def same_run(saved: dict, cfg: DictConfig) -> bool:
    """Whether a run's saved config (migrated to today's schema) is ``cfg`` but for ``RELAUNCH_FREE``."""
    saved = dict(saved)
    saved.pop("provenance", None)
    saved, now = OmegaConf.create(migrate_config(saved)), OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
    for c in (saved, now):
        for key in RELAUNCH_FREE:
            head, _, leaf = key.rpartition(".")
            node = OmegaConf.select(c, head) if head else c
            if node is not None and leaf in node:
                node.pop(leaf)
    return saved == now


def _sweep_continues(cfg: DictConfig):
    """A sweep relaunched into its own directory (``hydra.sweep.dir=<it>``) continues it: a job whose run
    directory already holds a run of the same config is skipped when evaluated (its final metrics are
    returned; the run may be an archive of its config.yaml and eval/ alone) or resumed from its
    checkpoint otherwise, as ``resume=<dir>`` (None returned, ``cfg.resume`` set). Any other job (a
    single run, a new directory, another config) returns None and is claimed as usual, so a different
    run into a held directory is still refused."""
    from hydra.types import RunMode

    run_dir = Path(HydraConfig.get().runtime.output_dir)
    metrics = run_dir / "eval" / "metrics.json"
    if HydraConfig.get().mode != RunMode.MULTIRUN or not held(run_dir) or not (run_dir / "config.yaml").is_file():
        return None
    if not same_run(OmegaConf.to_container(OmegaConf.load(run_dir / "config.yaml")), cfg):
        return None  # claim() refuses it, naming the directory
    if metrics.is_file():
        m = json.loads(metrics.read_text())
        log.info("sweep: %s is already finished and evaluated; skipped", run_dir)
        return {**{f"{method}/{split}/{k}": v for method in ("policy", "base") for split, r in m[method].items()
                   for k, v in r.items()}, "pruned": False, "skipped": True}
    log.info("sweep: %s continues from its checkpoint", run_dir)
    cfg.resume = str(run_dir)
    return None


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")
def main(cfg: DictConfig) -> dict | None:
    try:
        return _job(cfg)
    except Exception:  # the job's own log keeps the traceback (a sweep's launcher only passes the exception on)
        log.exception("the job failed")
        raise


def _job(cfg: DictConfig) -> dict | None:
    begin_job()
    if cfg.task not in TASKS:
        raise ValueError(f"unknown task={cfg.task!r}; choose one of {TASKS}")
    overrides = list(HydraConfig.get().overrides.task)
    if cfg.task == "train" and not cfg.resume:
        from .checks import check_config

        check_config(cfg)  # before the run directory is claimed and any data prepared
        done = _sweep_continues(cfg)
        if done is not None:
            return done
        if cfg.resume:  # a sweep's job continued: its config is the saved one, the launch's overrides are its own
            overrides = []
    if cfg.resume:
        run_dir = Path(cfg.resume)
        cfg = _resume_config(run_dir, overrides)
        claim(run_dir, resume=True)
        _save_config(run_dir, cfg, json.loads((run_dir / "provenance.json").read_text())
                     if (run_dir / "provenance.json").is_file() else None)
    else:
        run_dir = Path(HydraConfig.get().runtime.output_dir)
        claim(run_dir, resume=False)
        _save_config(run_dir, cfg, write_provenance(run_dir, overrides))
    if cfg.task == "demo":
        from .demo import run_demo

        run_demo(cfg, run_dir)
        return
    from .evaluation.evaluate import evaluate_run
    from .train import train

    with phase("training"):
        out = train(cfg, run_dir)
    logger = out["logger"]
    if out["pruned"]:
        logger.close()
        return {"pruned": True, "frames": out["frames"]}
    with phase("evaluation"):
        res = evaluate_run(cfg, run_dir)
    flat = {f"{method}/{split}/{k}": v for method in ("policy", "base") for split, m in res[method].items()
            for k, v in m.items()}
    matched = {f"matched/{method}/{split}/{k}": v for split, m in res["matched"].items()
               for method in ("policy", "base") for k, v in m[method].items()}
    logger.log({f"final/{k}": v for k, v in (flat | matched).items()}, out["frames"])
    if res["visuals"].get("video") is not None:
        logger.video("eval/rollout", res["visuals"]["video"], out["frames"])
    logger.close()
    print(f"run directory: {run_dir}")
    print((run_dir / "eval" / "summary.md").read_text())
    line, seconds = timing_summary()
    atomic_write_text(run_dir / "timing.json", json.dumps(seconds, indent=1) + "\n")
    log.info("%s", line)
    print(line)
    return {**flat, "pruned": False, "frames": out["frames"]}

# Hydra's shell completion knows ``app ...`` and ``python script.py ...`` but not ``python -m tactiskill``:
# its install script is replaced by one that also completes that form, and a query's command line is
# rewritten to the ``tactiskill ...`` form Hydra parses.
_MODULE_FORM = re.compile(r"^(\s*\S*python[0-9.]*\s+-m\s+tactiskill)(?=\s|$)")
BASH_COMPLETION = r"""_tactiskill_completion()
{
    local words=($COMP_LINE)
    if [ "${words[0]##*/}" != "tactiskill" ] && { [ "${words[1]}" != "-m" ] || [ "${words[2]}" != "tactiskill" ]; }; then
        return  # another python command: the default completion
    fi
    local helper="${words[0]} -m tactiskill"
    [ "${words[0]##*/}" == "tactiskill" ] && helper="${words[0]}"
    local choices
    choices=$(COMP_POINT=$COMP_POINT COMP_LINE=$COMP_LINE $helper -sc query=bash 2>/dev/null)
    COMPREPLY=($(compgen -o nospace -o default -W "$choices" -- "${COMP_WORDS[COMP_CWORD]}"))
}
COMP_WORDBREAKS=${COMP_WORDBREAKS//=}
complete -o nospace -o default -F _tactiskill_completion python python3 tactiskill
"""


def _completion(argv: list[str]) -> bool:
    """Handle ``-sc install=bash`` (print :data:`BASH_COMPLETION`; True: nothing else to do) and rewrite a
    ``-sc query=bash`` command line of the ``python -m tactiskill`` form for Hydra."""
    if "-sc" not in argv and "--shell-completion" not in argv:
        return False
    if "install=bash" in argv:
        print(BASH_COMPLETION)
        return True
    line = os.environ.get("COMP_LINE", "")
    m = _MODULE_FORM.match(line)
    if m:
        os.environ["COMP_LINE"] = "tactiskill" + line[m.end(1):]
        point = int(os.environ.get("COMP_POINT", len(line)))
        os.environ["COMP_POINT"] = str(max(point - m.end(1) + len("tactiskill"), 0))
    return False


if __name__ == "__main__":
    if not _completion(sys.argv[1:]):
        main()

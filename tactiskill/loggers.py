"""Experiment loggers: TorchRL's W&B logger (offline by default), its TensorBoard logger and/or its CSV
logger, behind one ``log(dict, step)`` call, every backend with the same keys. The W&B run id is kept so
a resumed run continues the same logged run.

View an offline run with ``wandb sync <run>/wandb/offline-run-*`` (or a local W&B server), TensorBoard
runs with ``tensorboard --logdir <run or sweep dir>`` (event files under ``<run>/logs/tensorboard``); the
CSV files are ``<run>/logs/csv/scalars/<name>.csv`` (one ``step,value`` row per log).
"""

from __future__ import annotations

import logging
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)
BACKENDS = ("wandb", "tensorboard", "csv")


def run_name(cfg: DictConfig, overrides=None) -> str:
    """A W&B run name from the launch overrides (default: Hydra's; bookkeeping ones left out) and the seed,
    e.g. ``reward=no_safety,env.num_envs=32-s1``; ``<experiment>-<reward>-<robot>-s<seed>`` without any."""
    if overrides is None:
        from hydra.core.hydra_config import HydraConfig

        overrides = list(HydraConfig.get().overrides.task) if HydraConfig.initialized() else []
    skip = ("seed", "hydra", "logger", "resume", "optuna", "sweep")
    kept = []
    for o in overrides:
        o = str(o).lstrip("+~")
        key = o.split("=", 1)[0]
        if key.split(".")[0] not in skip and key != "experiment.video":
            kept.append(o)
    base = ",".join(kept) if kept else f"{cfg.experiment.name}-{cfg.reward.name}-{cfg.robot.name}"
    return f"{base[:100]}-s{cfg.seed}"


def run_tags(cfg: DictConfig, group: str | None) -> list[str]:
    """W&B tags: robot, reward, base, the sweep's group and the Optuna trial (where there is one)."""
    tags = [f"robot={cfg.robot.name}", f"reward={cfg.reward.name}", f"base={cfg.base.kind}"]
    if group:
        tags.append(f"sweep={group}")
    if cfg.get("optuna") is not None:
        tags.append(f"trial={cfg.optuna.trial}")
    return [t[:64] for t in tags]  # W&B's tag length limit


def _sweep_group() -> str | None:
    """Jobs of one multirun/sweep share a W&B group: the sweep directory's name."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if not HydraConfig.initialized():
        return None
    hc = HydraConfig.get()
    return Path(hc.sweep.dir).name if hc.mode == RunMode.MULTIRUN else None


class RunLogger:
    def __init__(self, cfg: DictConfig, run_dir: Path, run_id: str | None = None):
        lc = cfg.logger
        unknown = [b for b in lc.backends if b not in BACKENDS]
        if unknown:
            raise KeyError(f"logger.backends: unknown {unknown}; choose from {BACKENDS}")
        self.loggers = []
        self.run_id = run_id
        logs = run_dir / "logs"
        if "csv" in lc.backends:
            from torchrl.record.loggers.csv import CSVLogger

            self.loggers.append(CSVLogger(exp_name="csv", log_dir=str(logs)))
        if "tensorboard" in lc.backends:
            from torchrl.record.loggers.tensorboard import TensorboardLogger

            self.loggers.append(TensorboardLogger(exp_name="tensorboard", log_dir=str(logs)))
        if "wandb" in lc.backends:
            from torchrl.record.loggers.wandb import WandbLogger

            logs.mkdir(parents=True, exist_ok=True)
            group = lc.group or _sweep_group()
            wb = WandbLogger(exp_name=run_name(cfg), offline=bool(lc.offline), save_dir=str(logs), project=lc.project,
                             id=run_id, log_env_packages=False, group=group, tags=run_tags(cfg, group),
                             job_type=str(cfg.algo.stage))
            self.run_id = wb.experiment.id
            self.loggers.append(wb)
        if not self.run_id:
            self.run_id = run_dir.name
        self.csv_dir = logs / "csv" / "scalars"

    def hparams(self, cfg: DictConfig) -> None:
        flat = OmegaConf.to_container(cfg, resolve=True)
        for lg in self.loggers:
            try:
                lg.log_hparams(flat)
            except Exception as e:  # CSV logger writes text; never fail a run on hparams
                log.debug("log_hparams failed on %s: %s", type(lg).__name__, e)

    def log(self, values: dict[str, float], step: int) -> None:
        for lg in self.loggers:
            for k, v in values.items():
                lg.log_scalar(k, float(v), step=int(step))

    def video(self, name: str, path: Path, step: int) -> None:
        """Log a rendered mp4 file to W&B (from the file: no re-encoding, no moviepy); never fails a run."""
        for lg in self.loggers:
            if type(lg).__name__ == "WandbLogger":
                try:
                    import wandb

                    lg.experiment.log({name: wandb.Video(str(path), format="mp4")}, step=int(step))
                except Exception as e:
                    log.warning("video %s not logged to W&B: %s", path, e)

    def close(self) -> None:
        for lg in self.loggers:
            exp = getattr(lg, "experiment", None)
            if hasattr(exp, "finish"):
                exp.finish()
            elif hasattr(exp, "close"):  # TensorBoard's SummaryWriter: flush the event file
                exp.close()

"""``python -m tactiskill``: the Hydra entry point (config in ``conf/``)."""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

CONF_DIR = str(Path(__file__).resolve().parent.parent / "conf")
TASKS = ("demo",)


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="config")
def main(cfg: DictConfig) -> None:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    if cfg.task not in TASKS:
        raise ValueError(f"unknown task={cfg.task!r}; choose one of {TASKS}")
    (run_dir / "config.yaml").write_text(OmegaConf.to_yaml(cfg, resolve=True))
    if cfg.task == "demo":
        from .demo import run_demo

        run_demo(cfg, run_dir)


if __name__ == "__main__":
    main()

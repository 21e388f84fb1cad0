"""Config schema of the Optuna sweeper, registered as ``hydra/sweeper: optuna``."""

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore


@dataclass
class OptunaSweeperConf:
    _target_: str = "hydra_plugins.tactiskill_optuna.sweeper.OptunaSweeper"
    study_name: str = "tactiskill"
    storage: Any = None  # null: journal file <hydra.sweep.dir>/<study_name>.journal; or a .journal path / RDB URL
    direction: str = "maximize"
    metric: str = "policy/eval/success_tac"  # a key of the dict the training run returns
    n_trials: int = 20
    n_jobs: int = 1  # trials launched per batch (parallel with a parallel launcher)
    seeds: list = field(default_factory=lambda: [0])  # repeats per trial, values averaged
    sampler: dict = field(default_factory=lambda: {"name": "tpe", "seed": 0})
    pruner: dict = field(default_factory=lambda: {"name": "none"})
    params: dict = field(default_factory=dict)  # override key -> Hydra sweep syntax
    max_failures: int = 3  # failed trials (of this process) after which the sweep stops, non-zero
    heartbeat_interval: Any = 60  # s, RDB storages: a running trial's heartbeat (a dead worker's trial is
    #                               failed and retried by any worker after 2 intervals); null: off


ConfigStore.instance().store(group="hydra/sweeper", name="optuna", node=OptunaSweeperConf, provider="tactiskill")

"""A Hydra sweeper driving an Optuna study through whichever Hydra launcher is configured.

Each trial is asked from the study (persistent storage, see :mod:`tactiskill.search`), launched as one
job per seed with the trial's parameters as overrides plus ``+optuna.*`` keys (so the training run can
report intermediate eval metrics and be pruned), and told the mean of the returned ``metric``. A rerun
of a killed sweep loads the same study: trials that a dead worker left RUNNING are marked FAIL and
their parameters enqueued again (a worker on this host by its pid; on an RDB storage, any host's by
Optuna's heartbeat, ``heartbeat_interval``, which a worker records while it runs a trial); the sweep
stops when ``n_trials`` trials have finished
(COMPLETE or PRUNED), counting every worker sharing the storage.

Before the first trial the job config is composed at the extremes of the search space and checked
(:func:`tactiskill.checks.check_config`): a config error fails the sweep at once. A trial whose job
fails is told FAIL; after ``max_failures`` failed trials of this process the sweep stops with the first
failure's traceback (a failing trial does not count toward ``n_trials``, so without the limit a broken
config would run failing trials forever).
"""

from __future__ import annotations

import logging
import traceback
import warnings
from pathlib import Path

import optuna
from hydra.core.utils import JobStatus
from hydra.plugins.sweeper import Sweeper
from omegaconf import OmegaConf

from tactiskill import search as S

log = logging.getLogger(__name__)
DONE = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)


class OptunaSweeper(Sweeper):
    def __init__(self, study_name, storage, direction, metric, n_trials, n_jobs, seeds, sampler, pruner, params,
                 max_failures=3, heartbeat_interval=60):
        super().__init__()
        self.max_failures = int(max_failures)
        self.heartbeat = None if heartbeat_interval in (None, 0) else float(heartbeat_interval)
        if self.max_failures < 1:
            raise ValueError(f"hydra.sweeper.max_failures={max_failures}: must be an integer >= 1")
        self.failures: list = []  # (trial number, exception) of the trials this process saw fail
        self.study_name, self.storage_url, self.direction, self.metric = study_name, storage, direction, metric
        self.n_trials, self.n_jobs = int(n_trials), max(int(n_jobs), 1)
        self.seeds = list(seeds or [0])
        self.sampler_cfg = dict(sampler or {})
        self.pruner_cfg = dict(pruner or {})
        self.params = dict(params or {})

    def setup(self, *, hydra_context, task_function, config) -> None:
        from hydra.core.plugins import Plugins

        self.config, self.hydra_context = config, hydra_context
        self.launcher = Plugins.instance().instantiate_launcher(hydra_context=hydra_context, task_function=task_function,
                                                                config=config)

    # -- the sweep ---------------------------------------------------------------------------
    def sweep(self, arguments):
        sweep_dir = Path(self.config.hydra.sweep.dir)
        sweep_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(self.config, sweep_dir / "multirun.yaml")
        cli_space = {a.split("=", 1)[0]: a.split("=", 1)[1] for a in arguments if "=" in a}
        space, fixed = S.parse_space({**self.params, **cli_space})
        if not space:
            raise ValueError("optuna sweeper: no search space (hydra.sweeper.params or sweep overrides)")
        self._preflight({**self.params, **cli_space})
        S.sampler(self.sampler_cfg, space)  # a sampler that cannot take the space fails before any study exists
        # storage null: the sweep dir's journal
        st, where = S.storage(self.storage_url, self.study_name, root=sweep_dir, heartbeat=self.heartbeat)
        try:
            study = optuna.create_study(study_name=self.study_name, storage=st, direction=self.direction,
                                        pruner=S.pruner(self.pruner_cfg), load_if_exists=True)
        except optuna.exceptions.DuplicatedStudyError:  # another worker created it between check and create
            study = optuna.load_study(study_name=self.study_name, storage=st, pruner=S.pruner(self.pruner_cfg))
        # a resumed study continues the sampler's stream instead of replaying the first proposals
        scfg = dict(self.sampler_cfg)
        if scfg.get("seed") is not None:
            scfg["seed"] = int(scfg["seed"]) + len(study.trials)
        study.sampler = S.sampler(scfg, space)
        log.info("optuna study %r in %s: %d trials so far", self.study_name, where, len(study.trials))
        S.recover(study)
        while True:
            trials = study.get_trials(deepcopy=False)
            finished = sum(t.state in DONE for t in trials)
            running = sum(t.state == optuna.trial.TrialState.RUNNING for t in trials)
            todo = min(self.n_jobs, self.n_trials - finished - running)
            if todo <= 0:
                if running and finished < self.n_trials:  # other workers still run the last trials
                    import time

                    time.sleep(1.0)
                    S.recover(study)  # unless their worker died meanwhile
                    continue
                break
            batch = [t for t in (self._ask_unique(study, space) for _ in range(todo)) if self._in_budget(study, t)]
            if batch:
                self._run_batch(study, batch, fixed, where)
                if len(self.failures) >= self.max_failures:
                    number, exc = self.failures[0]
                    tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
                    log.error("%d failed trials (hydra.sweeper.max_failures=%d); the first, trial %d:\n%s",
                              len(self.failures), self.max_failures, number, tb)
                    raise RuntimeError(f"optuna sweeper: {len(self.failures)} trials failed "
                                       f"(hydra.sweeper.max_failures={self.max_failures}); the first (trial {number}): "
                                       f"{type(exc).__name__}: {exc}") from exc
        print(S.summary(study))
        for p in S.write_plots(study, sweep_dir / "optuna"):
            log.info("wrote %s", p)
        try:
            best = study.best_trial
            OmegaConf.save(OmegaConf.create({"value": best.value, "params": best.params, "number": best.number}),
                           sweep_dir / "optuna" / "best.yaml")
        except ValueError:
            pass
        return study

    def _preflight(self, params: dict) -> None:
        """Compose the job config at each extreme of the search space and check it (before any trial)."""
        from tactiskill.checks import check_config

        for point in S.extremes(params):
            overrides = [f"{k}={_fmt(v)}" for k, v in point.items()] + [f"seed={self.seeds[0]}"]
            try:
                cfg = self.hydra_context.config_loader.load_sweep_config(self.config, overrides)
                check_config(cfg)
            except Exception as e:
                raise ValueError(f"optuna sweeper: the job config does not hold at {' '.join(overrides)}: {e}") from e

    def _in_budget(self, study, trial) -> bool:
        """Trial numbers are assigned atomically by the storage, so the first ``n_trials`` live ones win;
        a trial another worker's concurrent ask pushed past the budget is closed (FAIL, over_budget)."""
        ahead = sum(t.number < trial.number and t.state in (*DONE, optuna.trial.TrialState.RUNNING)
                    for t in study.get_trials(deepcopy=False))
        if ahead < self.n_trials:
            return True
        trial.set_user_attr("over_budget", True)
        study.tell(trial, state=optuna.trial.TrialState.FAIL)
        return False

    def _ask_unique(self, study, space):
        """Ask a trial whose parameters no live or finished trial has (concurrent workers with equal
        sampler seeds could otherwise draw the same point)."""
        for _ in range(20):
            with warnings.catch_warnings():  # Optuna: heartbeats are meant for Study.optimize (here: S.Heartbeat)
                warnings.filterwarnings("ignore", "Heartbeat of storage", UserWarning)
                trial = study.ask(space)
            seen = [t.params for t in study.get_trials(deepcopy=False) if t.number != trial.number
                    and t.state in (*DONE, optuna.trial.TrialState.RUNNING)]
            if trial.params not in seen or isinstance(study.sampler, optuna.samplers.GridSampler):
                trial.set_user_attr("worker", S.worker_tag())
                return trial
            trial.set_user_attr("duplicate", True)
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
            study.sampler.reseed_rng()
        raise RuntimeError("optuna sweeper: the sampler keeps proposing points already tried")

    def _run_batch(self, study, batch, fixed, where) -> None:
        jobs, owners = [], []
        for trial in batch:
            for k, seed in enumerate(self.seeds):
                ov = [f"{key}={_fmt(v)}" for key, v in {**fixed, **trial.params}.items()]
                ov += [f"seed={seed}", f"+optuna.storage='{where}'", f"+optuna.study={self.study_name}",
                       f"+optuna.trial={trial.number}", f"+optuna.metric='{self.metric}'",
                       f"+optuna.report={'true' if k == 0 else 'false'}", f"+optuna.pruner={self._pruner_override()}"]
                jobs.append(ov)
                owners.append(trial)
        first = min(t.number for t in batch) * len(self.seeds)
        with S.Heartbeat(study, batch):
            results = self.launcher.launch(jobs, initial_job_idx=first)
        for trial in batch:
            rets = [r for r, o in zip(results, owners) if o is trial]
            state = study._storage.get_trial(trial._trial_id).state
            if state.is_finished():  # closed elsewhere (e.g. failed by a recovering worker): leave it
                log.warning("trial %d was closed as %s while it ran", trial.number, state.name)
                continue
            if any(r.status != JobStatus.COMPLETED for r in rets):
                errors = [r._return_value for r in rets if r.status != JobStatus.COMPLETED]
                log.warning("trial %d failed: %s", trial.number, errors)
                self.failures.append((trial.number, errors[0]))
                study.tell(trial, state=optuna.trial.TrialState.FAIL)
                continue
            values = [r.return_value for r in rets]
            if any(v.get("pruned") for v in values):
                study.tell(trial, state=optuna.trial.TrialState.PRUNED)
                continue
            missing = [v for v in values if self.metric not in v]
            if missing:
                known = sorted(missing[0])[:12]
                raise KeyError(f"hydra.sweeper.metric={self.metric!r} not among the returned metrics {known}")
            study.tell(trial, sum(float(v[self.metric]) for v in values) / len(values))


    def _pruner_override(self) -> str:
        """The pruner travels with the job (Optuna keeps it in the process, not in the storage)."""
        return "{" + ",".join(f"{k}:{_fmt(v)}" for k, v in self.pruner_cfg.items()) + "}"


def _fmt(v) -> str:
    if isinstance(v, str):
        return v
    return repr(v) if isinstance(v, float) else str(v)

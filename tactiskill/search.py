"""Optuna search pieces shared by the Hydra sweeper (``hydra/sweeper=optuna``) and training runs.

Search space: Hydra sweep syntax per parameter, as the official plugin reads it:
    interval(a, b)             -> FloatDistribution(a, b)   (int(interval(a, b)) -> IntDistribution)
    tag(log, interval(a, b))   -> the same, log-scaled
    range(a, b[, step])        -> IntDistribution(a, b - step, step)   (Hydra's stop is exclusive)
    choice(x, y, ...)          -> CategoricalDistribution
    a plain value              -> fixed for every trial
Storage: a journal file (default ``<sweep dir>/<study>.journal``; safe for several processes on one
file system, NFS included) or any RDB URL (``postgresql://...``; ``sqlite:///`` for one process).
Open a study in the dashboard with ``optuna-dashboard <storage>`` (journal files:
``optuna-dashboard outputs/sweeps/<study>-<time>/<study>.journal``).
"""

from __future__ import annotations

import logging
import os
import socket
import sys
from dataclasses import dataclass
from pathlib import Path

import optuna
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import ChoiceSweep, IntervalSweep, RangeSweep

from .cli import arg, run
from .study_plots import write_plots

log = logging.getLogger(__name__)
SAMPLERS = ("tpe", "cmaes", "random", "grid")
PRUNERS = ("none", "median", "hyperband")


def parse_space(params: dict) -> tuple[dict, dict]:
    """(distributions, fixed values) from ``{override key: sweep string}``."""
    parser = OverridesParser.create()
    dists, fixed = {}, {}
    for key, spec in (params or {}).items():
        try:
            ov = parser.parse_override(f"{key}={spec}")
        except Exception as e:
            raise ValueError(f"sweep params.{key}: cannot parse {spec!r} ({e})") from e
        v = ov.value()
        log_scale = "log" in getattr(v, "tags", set())
        if isinstance(v, IntervalSweep):
            if isinstance(v.start, int) and isinstance(v.end, int):
                dists[key] = optuna.distributions.IntDistribution(v.start, v.end, log=log_scale)
            else:
                dists[key] = optuna.distributions.FloatDistribution(float(v.start), float(v.end), log=log_scale)
        elif isinstance(v, RangeSweep):
            step = v.step or 1
            dists[key] = optuna.distributions.IntDistribution(int(v.start), int(v.stop - step), step=int(step),
                                                              log=log_scale)
        elif isinstance(v, ChoiceSweep):
            dists[key] = optuna.distributions.CategoricalDistribution(list(v.list))
        elif ov.is_sweep_override():
            raise ValueError(f"sweep params.{key}: {spec!r} is not a supported search space")
        else:
            fixed[key] = v
    return dists, fixed


def extremes(params: dict) -> list[dict]:
    """Per distribution its low and high (first and last choice), other parameters at their low:
    what a sweep file is validated with."""
    dists, fixed = parse_space(params)

    def ends(d):
        if isinstance(d, optuna.distributions.CategoricalDistribution):
            return d.choices[0], d.choices[-1]
        return d.low, d.high

    low = {k: ends(d)[0] for k, d in dists.items()}
    out = [{**fixed, **low}]
    for k, d in dists.items():
        out.append({**fixed, **low, k: ends(d)[1]})
    return out


def storage(url: str | None, study_name: str, root: Path = Path("outputs/sweeps"), create: bool = True,
            heartbeat: float | None = None):
    """An Optuna storage: a journal file by default (``<root>/<study>.journal``, or a path ending in
    .journal), else an RDB URL. ``create=False``: a journal file must exist already. ``heartbeat`` (s, RDB
    only): running trials record a heartbeat (:class:`Heartbeat`), and one silent for two intervals is
    failed and its parameters enqueued again by :func:`recover`, from any host."""
    if url is None or str(url).endswith(".journal"):
        path = Path(url) if url else Path(root) / f"{study_name}.journal"
        if not create and not path.is_file():
            raise FileNotFoundError(f"storage={path}: no such journal file")
        path.parent.mkdir(parents=True, exist_ok=True)
        from optuna.storages.journal import JournalFileBackend, JournalStorage

        return JournalStorage(JournalFileBackend(str(path))), str(path)
    if heartbeat:
        hb = max(int(round(float(heartbeat))), 1)
        import warnings

        with warnings.catch_warnings():  # Optuna marks the heartbeat experimental
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            return optuna.storages.RDBStorage(str(url), heartbeat_interval=hb, grace_period=2 * hb,
                                              heartbeat_stale_trial_callback=_retry), str(url)
    return optuna.storages.RDBStorage(str(url)), str(url)


def _retry(study: optuna.Study, trial: optuna.trial.FrozenTrial, why: str = "lost its worker's heartbeat") -> None:
    """A trial failed because its worker died (by default: a stale heartbeat): run its parameters again."""
    log.warning("trial %d %s: marked failed, retried", trial.number, why)
    study.enqueue_trial(trial.params, user_attrs={"retry_of": trial.number})


def _beats(storage) -> bool:
    """Whether a study's storage (RDB, possibly behind Optuna's cache) records heartbeats."""
    return hasattr(storage, "record_heartbeat") and storage.get_heartbeat_interval() is not None


class Heartbeat:
    """Records a heartbeat for the given trials every interval in a daemon thread (while a worker runs
    them), where the storage has heartbeats enabled; a no-op otherwise. Use as a context manager."""

    def __init__(self, study: optuna.Study, trials):
        import threading

        self.storage, self.ids = study._storage, [t._trial_id for t in trials]
        self.enabled = _beats(self.storage)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._beat, daemon=True) if self.enabled else None

    def _beat(self) -> None:
        interval = self.storage.get_heartbeat_interval()
        while True:
            for tid in self.ids:
                try:
                    self.storage.record_heartbeat(tid)
                except Exception as e:  # a trial closed meanwhile, a transient database error
                    log.debug("heartbeat of trial id %d not recorded: %s", tid, e)
            if self.stop.wait(interval):
                return

    def __enter__(self):
        if self.thread is not None:
            self.thread.start()
        return self

    def __exit__(self, *exc):
        if self.thread is not None:
            self.stop.set()
            self.thread.join()


def recover(study: optuna.Study) -> None:
    """Fail and retry the trials whose worker died: a stale heartbeat (RDB storages with heartbeats, any
    host), or a RUNNING trial whose sweep process on this host is gone (:func:`worker_alive`)."""
    import datetime

    if _beats(study._storage):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            optuna.storages.fail_stale_trials(study)
    now = datetime.datetime.now()
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        tag = t.user_attrs.get("worker")
        if tag is None and t.datetime_start and (now - t.datetime_start).total_seconds() < 60:
            continue  # just asked by another worker, which has not tagged it yet
        if not worker_alive(tag):
            study.tell(t.number, state=optuna.trial.TrialState.FAIL)
            _retry(study, t, "was left running by a dead worker")


def sampler(cfg: dict, space: dict):
    name, seed = str(cfg.get("name", "tpe")), cfg.get("seed")
    if name == "tpe":
        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=int(cfg.get("n_startup_trials", 10)))
    if name == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=seed)
    if name == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    if name == "grid":
        grid = {}
        for k, d in space.items():
            if isinstance(d, optuna.distributions.CategoricalDistribution):
                grid[k] = list(d.choices)
            elif isinstance(d, optuna.distributions.IntDistribution):
                grid[k] = list(range(d.low, d.high + 1, d.step))
            else:
                raise ValueError(f"sampler grid: {k} is continuous; give it as choice(...) or range(...)")
        return optuna.samplers.GridSampler(grid, seed=seed)
    raise KeyError(f"hydra.sweeper.sampler.name: unknown {name!r}; choose one of {SAMPLERS}")


def pruner(cfg: dict):
    name = str((cfg or {}).get("name", "none"))
    if name == "none":
        return optuna.pruners.NopPruner()
    if name == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=int(cfg.get("n_startup_trials", 2)),
                                           n_warmup_steps=int(cfg.get("n_warmup_steps", 0)))
    if name == "hyperband":
        return optuna.pruners.HyperbandPruner(min_resource=int(cfg.get("min_resource", 1)),
                                              max_resource=cfg.get("max_resource", "auto"))
    raise KeyError(f"hydra.sweeper.pruner.name: unknown {name!r}; choose one of {PRUNERS}")


def worker_tag() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def worker_alive(tag: str | None) -> bool:
    """Whether the sweep process that started a trial still runs (only checkable on this host)."""
    if not tag or ":" not in tag:
        return False
    host, pid = tag.rsplit(":", 1)
    if host != socket.gethostname():
        return True  # another machine's worker: leave its trials alone
    try:
        os.kill(int(pid), 0)
    except (ProcessLookupError, ValueError):
        return False
    except PermissionError:
        return True
    return True


class TrialReporter:
    """Used by a training run launched as a trial (``+optuna.*`` overrides): the trial's first seed reports
    the intermediate eval metric and asks the study's pruner whether to stop; when it is pruned it marks
    the trial (user attribute ``pruned_at``), and the trial's other seeds stop at their next iteration."""

    def __init__(self, spec):
        st, _ = storage(spec.storage, spec.study)
        self.study = optuna.load_study(study_name=spec.study, storage=st, pruner=pruner(spec.get("pruner")))
        tid = [t for t in self.study.get_trials(deepcopy=False) if t.number == int(spec.trial)][0]._trial_id
        self.trial = optuna.trial.Trial(self.study, tid)
        self.metric, self.report_enabled = str(spec.metric), bool(spec.get("report", True))
        parts = self.metric.split("/")
        if len(parts) != 3 or parts[0] != "policy":
            raise ValueError(f"optuna.metric must read policy/<split>/<metric> to be reported, got {self.metric!r}")
        self.split, self.key = parts[1], parts[2]

    def report(self, value: float, step: int) -> bool:
        """Report ``value`` at ``step`` (the reporting seed); True when the pruner says stop, or (another
        seed) when the reporting seed was pruned."""
        if not self.report_enabled:
            return self.sibling_pruned()
        self.trial.report(float(value), int(step))
        if self.trial.should_prune():
            self.trial.set_user_attr("pruned_at", int(step))
            return True
        return False

    def record_run_dir(self, run_dir: Path, seed: int) -> None:
        """Name this seed's run directory on the trial (``trials.csv`` links each trial to its runs)."""
        self.trial.set_user_attr(f"run_dir_seed{seed}", str(Path(run_dir).resolve()))

    def sibling_pruned(self) -> bool:
        """Whether the trial's reporting seed was pruned (read from the storage; False for that seed)."""
        if self.report_enabled:
            return False
        return "pruned_at" in self.study._storage.get_trial(self.trial._trial_id).user_attrs


def summary(study: optuna.Study) -> str:
    states = {}
    for t in study.trials:
        states[t.state.name] = states.get(t.state.name, 0) + 1
    lines = [f"study {study.study_name}: " + ", ".join(f"{k} {v}" for k, v in sorted(states.items()))]
    try:
        b = study.best_trial
        lines.append(f"best trial #{b.number}: value {b.value:.4f} params {b.params}")
    except ValueError:
        lines.append("no completed trial yet")
    return "\n".join(lines)


@dataclass
class SearchArgs:
    storage: str = arg("journal file or RDB URL of the study")
    study: str = arg("the study name")
    out: Path | None = arg("plot folder (null: <storage dir>/<study>_plots)", None)


def _search(a: SearchArgs) -> int:
    st, _ = storage(a.storage, a.study, create=False)
    names = [s.study_name for s in optuna.get_all_study_summaries(st, include_best_trial=False)]
    if a.study not in names:
        raise KeyError(f"study={a.study!r}: not in {a.storage} (it holds {names or 'no study'})")
    study = optuna.load_study(study_name=a.study, storage=st)
    print(summary(study))
    for p in write_plots(study, a.out or Path(a.storage).parent / f"{a.study}_plots"):
        print("wrote", p)
    return 0


def main(argv=None) -> int:
    """``python -m tactiskill.search storage=<journal or URL> study=<name> [out=DIR]``: summary and plots."""
    return run("python -m tactiskill.search", main.__doc__, {None: (SearchArgs, _search, "a stored study")}, argv)


if __name__ == "__main__":
    sys.exit(main())

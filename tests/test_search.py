"""Sweeps: every sweep file composes at the extremes of its search space; the Optuna sweeper resumes a
killed study without losing or duplicating trials, shares a journal between two workers, and prunes."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import optuna
import pytest
from omegaconf import OmegaConf

from tactiskill import search as S
from tactiskill.config import compose_config
from tactiskill.envs.factory import env_config
from tactiskill.rewards.composer import RewardComposer
from .conftest import CHEAP

ROOT = Path(__file__).resolve().parents[1]
SWEEPS = sorted((ROOT / "sweeps").glob("*.yaml"))


def _grid_extremes(params: dict) -> list[dict]:
    choices = {k: str(v).split(",") for k, v in params.items()}
    first = {k: v[0] for k, v in choices.items()}
    return [first] + [{**first, k: v[-1]} for k, v in choices.items()]


@pytest.mark.parametrize("path", SWEEPS, ids=[p.stem for p in SWEEPS])
def test_sweep_file_composes_at_its_extremes(path):
    raw = OmegaConf.load(path)
    sweeper = raw.hydra.sweeper
    optuna_sweep = any("optuna" in str(d) for d in raw.get("defaults", []))
    params = OmegaConf.to_container(sweeper.params)
    points = S.extremes(params) if optuna_sweep else _grid_extremes(params)
    assert len(points) == len(params) + 1
    for point in points:
        cfg = compose_config([f"sweep={path.stem}", *[f"{k}={v}" for k, v in point.items()]])
        OmegaConf.to_container(cfg, resolve=True)
        env_config(cfg)
        RewardComposer(OmegaConf.to_container(cfg.reward.terms, resolve=True))
        for k, v in point.items():  # the override landed where the sweep meant it (a group: its name)
            got = OmegaConf.select(cfg, k)
            assert str(got.name if OmegaConf.is_dict(got) else got) == str(v), k


def test_search_space_syntax():
    d, fixed = S.parse_space({"a": "interval(0, 2)", "b": "tag(log, interval(0.001, 1))", "c": "choice(x, y)",
                              "d": "range(1, 5)", "e": "int(interval(1, 9))", "f": "3"})
    assert d["a"] == optuna.distributions.FloatDistribution(0.0, 2.0)
    assert d["b"].log and d["b"].low == 0.001
    assert d["c"].choices == ("x", "y")
    assert (d["d"].low, d["d"].high, d["d"].step) == (1, 4, 1)
    assert isinstance(d["e"], optuna.distributions.IntDistribution)
    assert fixed == {"f": 3}
    with pytest.raises(ValueError, match="params.g"):
        S.parse_space({"g": "interval(0"})


def _sweep_cmd(tmp, synth_root, *extra):
    return [sys.executable, "-m", "tactiskill", "-m", "sweep=smoke", f"dataset.root={synth_root}", "dataset.split=train",
            "dataset.max_sequences=1", f"hydra.sweeper.storage={tmp / 'study.journal'}", f"hydra.sweep.dir={tmp / 'sweep'}",
            *CHEAP, *extra]


def _env():
    return {**os.environ, "WANDB_SILENT": "true"}


def _study(tmp):
    st, _ = S.storage(str(tmp / "study.journal"), "smoke")
    return optuna.load_study(study_name="smoke", storage=st)


def _states(study):
    out = {}
    for t in study.trials:
        out[t.state.name] = out.get(t.state.name, 0) + 1
    return out


@pytest.mark.slow
def test_killed_sweep_resumes_to_exactly_n_trials(tmp_path, synth_root):
    cmd = _sweep_cmd(tmp_path, synth_root, "hydra.sweeper.pruner.name=none")
    err = open(tmp_path / "stderr.log", "w")  # a file, not a pipe: a full pipe would block the sweep
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=err, env=_env())
    deadline = time.time() + 600
    while time.time() < deadline and proc.poll() is None:
        if (tmp_path / "study.journal").exists():
            states = _states(_study(tmp_path))
            if states.get("COMPLETE", 0) >= 2 and states.get("RUNNING", 0) >= 1:
                break
        time.sleep(0.3)
    assert proc.poll() is None, (tmp_path / "stderr.log").read_text()[-3000:]
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = _study(tmp_path)
    assert _states(before)["COMPLETE"] == 2
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=_env(), timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    study = _study(tmp_path)
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(complete) == 4  # none lost, none extra
    failed = [t for t in study.trials if t.state == optuna.trial.TrialState.FAIL and not t.user_attrs.get("duplicate")]
    assert len(failed) == 1  # the trial running at the kill, retried with the same parameters
    assert any(t.user_attrs.get("retry_of") == failed[0].number and t.params == failed[0].params for t in complete)
    assert len({tuple(sorted(t.params.items())) for t in complete}) == 4
    assert (tmp_path / "sweep" / "optuna" / "history.png").stat().st_size > 1000
    assert (tmp_path / "sweep" / "optuna" / "history.html").is_file()
    # a rerun into the finished sweep's directory runs nothing and touches none of its run directories
    runs = sorted(p for p in (tmp_path / "sweep").rglob("*") if p.is_file() and p.parent.name.isdigit())
    stamp = {p: (p.stat().st_mtime_ns, p.stat().st_size) for p in runs}
    again = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=_env(), timeout=600)
    assert again.returncode == 0, again.stderr[-3000:]
    assert len(_study(tmp_path).trials) == len(study.trials)
    assert {p: (p.stat().st_mtime_ns, p.stat().st_size) for p in runs} == stamp


@pytest.mark.slow
def test_two_workers_share_one_journal(tmp_path, synth_root):
    cmd = _sweep_cmd(tmp_path, synth_root, "hydra.sweeper.pruner.name=none")
    logs = [tmp_path / f"stderr{i}.log" for i in range(2)]
    procs = [subprocess.Popen(cmd + [f"hydra.sweep.dir={tmp_path / f'sweep{i}'}"], cwd=ROOT, stdout=subprocess.DEVNULL,
                              stderr=open(logs[i], "w"), env=_env()) for i in range(2)]
    for p, log in zip(procs, logs):
        assert p.wait(timeout=900) == 0, log.read_text()[-6000:]
    study = _study(tmp_path)
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(complete) == 4
    assert len({tuple(sorted(t.params.items())) for t in complete}) == 4  # no duplicate trial
    pids = {int(t.user_attrs["worker"].rsplit(":", 1)[1]) for t in complete}
    assert pids <= {p.pid for p in procs}  # every finished trial was run by one of the two workers


@pytest.mark.slow
def test_pruner_stops_a_weak_trial_in_every_seed(tmp_path, synth_root):
    # trial 0 with a large alignment weight sets the median; trial 1 without it earns a lower eval return.
    # Two seeds per trial: seed 0 reports and is pruned; seed 1 (job 3) then stops before it trains.
    seeds = "hydra.sweeper.seeds=[0,1]"
    first = subprocess.run(_sweep_cmd(tmp_path, synth_root, "hydra.sweeper.n_trials=1", "reward.w_a=interval(5.0,5.0)",
                                      seeds), cwd=ROOT, capture_output=True, text=True, env=_env(), timeout=600)
    assert first.returncode == 0, first.stderr[-3000:]
    second = subprocess.run(_sweep_cmd(tmp_path, synth_root, "hydra.sweeper.n_trials=2", "reward.w_a=interval(0.0,0.0)",
                                       seeds), cwd=ROOT, capture_output=True, text=True, env=_env(), timeout=600)
    assert second.returncode == 0, second.stderr[-3000:]
    study = _study(tmp_path)
    assert [t.state.name for t in study.trials] == ["COMPLETE", "PRUNED"]
    assert study.trials[1].last_step is not None  # it reported before it was stopped
    assert study.trials[1].user_attrs["pruned_at"] == study.trials[1].last_step
    sibling = (tmp_path / "sweep" / "3" / "tactiskill.log").read_text()
    assert "optuna: trial 1 pruned (its first seed) at 0 frames" in sibling
    assert not (tmp_path / "sweep" / "3" / "eval" / "metrics.json").exists()  # and was not evaluated
    assert (tmp_path / "sweep" / "1" / "eval" / "metrics.json").exists()  # trial 0's second seed ran to the end


@pytest.mark.slow
@pytest.mark.parametrize("override,message", [
    ("reward.w_s=-1", "reward.w_s=-1: must be a number >= 0.0"),
    ("hydra.sweeper.sampler.name=grid", "sampler grid: reward.w_a is continuous; give it as choice(...) or range(...)"),
])
def test_a_config_error_fails_the_sweep_before_any_trial(tmp_path, synth_root, override, message):
    t = time.time()
    res = subprocess.run(_sweep_cmd(tmp_path, synth_root, override), cwd=ROOT, capture_output=True, text=True,
                         env=_env(), timeout=300)
    assert res.returncode != 0 and message in res.stderr, res.stderr[-3000:]
    assert time.time() - t < 120
    assert not (tmp_path / "study.journal").exists()  # no study, no trial


@pytest.mark.slow
def test_failing_trials_stop_the_sweep_with_the_first_traceback(tmp_path, synth_root):
    """A job that fails for a reason the pre-flight check cannot see (here a dataset root that does not
    exist) fails its trial; after hydra.sweeper.max_failures of them the sweep exits non-zero printing the
    first failure's traceback, and each failed job's own log holds its traceback."""
    missing = tmp_path / "no_such_dataset"
    cmd = _sweep_cmd(tmp_path, synth_root, f"dataset.root={missing}", "hydra.sweeper.max_failures=2",
                     "hydra.sweeper.n_trials=3")
    t = time.time()
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=_env(), timeout=300)
    assert res.returncode != 0, res.stderr[-3000:]
    assert time.time() - t < 120
    out = res.stdout + res.stderr  # Hydra's log goes to stdout, the final error to stderr
    assert "2 failed trials (hydra.sweeper.max_failures=2); the first, trial 0" in out
    assert "Traceback" in res.stderr and f"{missing}/manifest.json: dataset manifest does not exist" in res.stderr
    assert _states(_study(tmp_path)) == {"FAIL": 2}
    logs = sorted((tmp_path / "sweep").glob("*/tactiskill.log"))
    assert len(logs) == 2 and all("Traceback" in p.read_text() and str(missing) in p.read_text() for p in logs)


def test_search_names_a_missing_journal_or_study_and_creates_nothing(tmp_path):
    from tactiskill.search import main

    with pytest.raises(FileNotFoundError, match="no such journal file"):
        main([f"storage={tmp_path / 'typo.journal'}", "study=smoke"])
    assert not (tmp_path / "typo.journal").exists()
    st, where = S.storage(str(tmp_path / "s.journal"), "smoke")
    optuna.create_study(study_name="smoke", storage=st)
    with pytest.raises(KeyError, match=r"study='smok': not in .* \(it holds \['smoke'\]\)"):
        main([f"storage={where}", "study=smok"])


def test_a_sweep_is_a_config_group_choice_with_a_fresh_directory_per_launch():
    from hydra import compose, initialize_config_dir

    from tactiskill.config import CONF_DIR

    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=["sweep=smoke"], return_hydra_config=True)
    assert cfg.hydra.sweeper.study_name == "smoke" and cfg.experiment.name == "smoke"
    assert str(cfg.hydra.sweep.dir).startswith("outputs/sweeps/smoke-20")  # timestamped: never an old sweep's


def _toy_study(n_complete: int, n_pruned: int, two_params: bool = True) -> optuna.Study:
    """An in-memory study over two parameters: complete trials report 3 intermediate values, pruned
    ones stop after one; values rise with x."""
    import datetime

    study = optuna.create_study(study_name="toy", direction="maximize")
    space = {"reward.w_g": optuna.distributions.FloatDistribution(0.0, 1.0),
             "reward.w_a": optuna.distributions.FloatDistribution(0.0, 1.0)}
    for k in range(n_complete + n_pruned):
        x, y = (k + 1) / 10, ((k * 7) % 10) / 10
        start = datetime.datetime(2026, 12, 17, 12, 0) + datetime.timedelta(minutes=3 * k)
        params = {"reward.w_g": x, "reward.w_a": y} if two_params else {"reward.w_g": x}
        trial = optuna.trial.FrozenTrial(
            number=k, trial_id=k, system_attrs={}, params=params, distributions={name: space[name] for name in params},
            value=x + 0.1 * y if k < n_complete else None,
            state=optuna.trial.TrialState.COMPLETE if k < n_complete else optuna.trial.TrialState.PRUNED,
            intermediate_values={s: (x + 0.1 * y) * (s + 1) / 3 for s in range(3 if k < n_complete else 1)},
            user_attrs={"run_dir_seed0": f"/runs/{2 * k}", "run_dir_seed1": f"/runs/{2 * k + 1}",
                        **({} if k < n_complete else {"pruned_at": 0})},
            datetime_start=start, datetime_complete=start + datetime.timedelta(seconds=90))
        study.add_trial(trial)
    return study


def test_study_plots_show_pruned_trials_skip_blank_ones_and_table_every_trial(tmp_path):
    """A 6-trial study (4 complete, 2 pruned): history (pruned trials at their last intermediate value),
    intermediate values, timeline, importance, parallel coordinates and slices, HTML and PNG each, and a
    trials.csv linking each trial to its seeds' run directories; with 2 complete trials the parallel
    coordinates (blank at 2) are skipped."""
    import csv

    from tactiskill.study_plots import PLOTS, _history_points, write_plots

    study = _toy_study(4, 2)
    written = {p.name for p in write_plots(study, tmp_path / "six")}
    assert written == {f"{n}.{ext}" for n in PLOTS for ext in ("html", "png")} | {"trials.csv"}
    for name in PLOTS:
        assert (tmp_path / "six" / f"{name}.png").stat().st_size > 5000, name
    assert [s for _, _, s in _history_points(study)] == ["complete"] * 4 + ["pruned"] * 2
    rows = list(csv.DictReader((tmp_path / "six" / "trials.csv").open()))
    assert [r["state"] for r in rows] == ["COMPLETE"] * 4 + ["PRUNED"] * 2
    assert rows[5]["run_dirs"] == "/runs/10;/runs/11" and rows[5]["pruned_at"] == "0" and rows[5]["value"] == ""
    assert float(rows[0]["duration_s"]) == 90.0 and float(rows[0]["reward.w_g"]) == 0.1
    one = {p.name for p in write_plots(_toy_study(4, 0, two_params=False), tmp_path / "one")}
    assert "slice.png" in one and not {"parallel_coordinate.png", "importance.png"} & one  # one parameter
    few = {p.name for p in write_plots(_toy_study(2, 0), tmp_path / "two")}
    assert "parallel_coordinate.png" not in few and "parallel_coordinate.html" not in few
    assert {"history.png", "slice.png", "timeline.png"} <= few


def test_an_sqlite_study_fails_and_retries_the_trial_of_a_killed_worker_by_its_heartbeat(tmp_path):
    """A worker process asks a trial, beats its heartbeat (1 s) while it 'runs', and is killed with
    SIGKILL. Another process (here the test) recovers the study after the grace period: the trial is
    failed by Optuna's stale-heartbeat check and its parameters are enqueued again."""
    url = f"sqlite:///{tmp_path / 'study.db'}"
    st, _ = S.storage(url, "hb", heartbeat=1)
    optuna.create_study(study_name="hb", storage=st, direction="maximize")
    worker = f"""
import socket, time, optuna
from tactiskill import search as S
st, _ = S.storage({url!r}, "hb", heartbeat=1)
study = optuna.load_study(study_name="hb", storage=st)
trial = study.ask({{"reward.w_a": optuna.distributions.FloatDistribution(0.0, 5.0)}})
trial.set_user_attr("worker", "another-host:1")  # not this host's: only the heartbeat can tell it died
with S.Heartbeat(study, [trial]):
    print("running", trial.number, flush=True)
    time.sleep(600)
"""
    proc = subprocess.Popen([sys.executable, "-c", worker], cwd=ROOT, stdout=subprocess.PIPE, text=True, env=_env())
    assert proc.stdout.readline().split() == ["running", "0"]
    time.sleep(2.5)
    study = optuna.load_study(study_name="hb", storage=st)
    S.recover(study)
    assert study.trials[0].state == optuna.trial.TrialState.RUNNING  # alive: its heartbeat is fresh
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    time.sleep(3.0)  # past the 2 s grace period
    S.recover(study)
    trials = optuna.load_study(study_name="hb", storage=st).trials
    assert [t.state.name for t in trials] == ["FAIL", "WAITING"]
    assert trials[1].system_attrs["fixed_params"] == trials[0].params and trials[1].user_attrs["retry_of"] == 0

"""Plots and the trials table of an Optuna study (:func:`write_plots`): written by the sweeper when a
sweep ends and by ``python -m tactiskill.search``. HTML through plotly, PNG through Optuna's matplotlib
backend (no browser or kaleido needed); a plot the study cannot fill yet is skipped, never written blank."""

from __future__ import annotations

import logging
import warnings
from pathlib import Path

import optuna

log = logging.getLogger(__name__)


PLOTS = ("history", "intermediate_values", "timeline", "importance", "parallel_coordinate", "slice")


def _history_points(study: optuna.Study) -> list[tuple[int, float, str]]:
    """(trial, value, state) per finished trial: a complete trial's value, a pruned one's last reported
    intermediate value (Optuna's own history plot leaves pruned trials out)."""
    out = []
    for t in study.get_trials(deepcopy=False):
        if t.state == optuna.trial.TrialState.COMPLETE and t.value is not None:
            out.append((t.number, float(t.value), "complete"))
        elif t.state == optuna.trial.TrialState.PRUNED and t.intermediate_values:
            out.append((t.number, float(t.intermediate_values[max(t.intermediate_values)]), "pruned"))
    return out


def _missing(study: optuna.Study) -> dict[str, str | None]:
    """Per plot of :data:`PLOTS`, why it would be blank for this study (None: it has what it needs)."""
    trials = study.get_trials(deepcopy=False)
    done = [t for t in trials if t.state == optuna.trial.TrialState.COMPLETE]
    params = {k for t in done for k in t.params}
    distinct = {tuple(sorted(t.params.items())) for t in done}
    need = {"history": (len(_history_points(study)) >= 1, "no complete or pruned trial"),
            "intermediate_values": (any(t.intermediate_values for t in trials), "no intermediate values"),
            "timeline": (any(t.datetime_start for t in trials), "no started trial"),
            "importance": (len(distinct) >= 2 and len(params) >= 2,
                           "fewer than 2 distinct complete trials or 2 parameters (one's importance is 1)"),
            "parallel_coordinate": (len(done) >= 3 and len(params) >= 2,
                                    "fewer than 3 complete trials or 2 parameters (a slice plot says it all)"),
            "slice": (len(done) >= 1, "no complete trial")}
    return {name: None if ok else why for name, (ok, why) in need.items()}


def _history_figures(study: optuna.Study, out_dir: Path) -> list[Path]:
    """The history with pruned trials: HTML (plotly) and PNG (matplotlib)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import plotly.graph_objects as go

    pts = _history_points(study)
    best, run = [], None
    better = max if study.direction == optuna.study.StudyDirection.MAXIMIZE else min
    for n, v, state in pts:
        if state == "complete":
            run = v if run is None else better(run, v)
        if run is not None:
            best.append((n, run))
    fig = go.Figure()
    for state, symbol in (("complete", "circle"), ("pruned", "x")):
        xs = [(n, v) for n, v, s in pts if s == state]
        fig.add_scatter(x=[n for n, _ in xs], y=[v for _, v in xs], mode="markers", name=state, marker_symbol=symbol)
    fig.add_scatter(x=[n for n, _ in best], y=[b for _, b in best], mode="lines", name="best so far")
    fig.update_layout(title=f"{study.study_name}: optimisation history (pruned: last intermediate value)",
                      xaxis_title="trial", yaxis_title="objective")
    html = out_dir / "history.html"
    fig.write_html(str(html))
    f, ax = plt.subplots(figsize=(9, 5))
    for state, marker in (("complete", "o"), ("pruned", "x")):
        xs = [(n, v) for n, v, s in pts if s == state]
        ax.scatter([n for n, _ in xs], [v for _, v in xs], marker=marker, label=state)
    ax.step([n for n, _ in best], [b for _, b in best], where="post", label="best so far", color="k", lw=1)
    ax.set(xlabel="trial", ylabel="objective", title=f"{study.study_name}: history (pruned: last intermediate value)")
    ax.legend()
    png = out_dir / "history.png"
    f.savefig(png, dpi=90, bbox_inches="tight")
    plt.close(f)
    return [html, png]


def write_plots(study: optuna.Study, out_dir: Path) -> list[Path]:
    """History (pruned trials shown), intermediate values, timeline, importances, parallel coordinates
    and slices as HTML and PNG, each only where the study has what it needs (a plot that would be blank
    is skipped with the reason logged), and ``trials.csv``."""
    from optuna import visualization as vis

    out_dir.mkdir(parents=True, exist_ok=True)
    written = [write_trials_csv(study, out_dir / "trials.csv")]
    fns = {"intermediate_values": vis.plot_intermediate_values, "timeline": vis.plot_timeline,
           "importance": vis.plot_param_importances, "parallel_coordinate": vis.plot_parallel_coordinate,
           "slice": vis.plot_slice}
    missing = _missing(study)
    for name in PLOTS:
        why = missing[name]
        if why:
            log.info("optuna plot %s skipped: %s", name, why)
            continue
        if name == "history":
            written += _history_figures(study, out_dir)
            continue
        try:
            fig = fns[name](study)
        except Exception as e:  # e.g. importances need variation in the completed trials
            log.warning("optuna plot %s skipped: %s", name, e)
            continue
        html = out_dir / f"{name}.html"
        fig.write_html(str(html))
        written.append(html)
        written += _png(study, name, out_dir)
    return written


def _png(study, name: str, out_dir: Path) -> list[Path]:
    """PNG through Optuna's matplotlib backend (no browser or kaleido needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from optuna.visualization import matplotlib as mvis

    fn = {"intermediate_values": mvis.plot_intermediate_values, "timeline": mvis.plot_timeline,
          "parallel_coordinate": mvis.plot_parallel_coordinate, "importance": mvis.plot_param_importances,
          "slice": mvis.plot_slice}[name]
    try:
        with warnings.catch_warnings():  # the matplotlib backend is marked experimental
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            ax = fn(study)
    except Exception as e:
        log.warning("optuna png %s skipped: %s", name, e)
        return []
    fig = (ax.flat[0] if hasattr(ax, "flat") else ax).figure
    fig.set_size_inches(max(9, fig.get_size_inches()[0]), 5)
    path = out_dir / f"{name}.png"
    fig.savefig(path, dpi=90, bbox_inches="tight")
    plt.close(fig)
    return [path]


def write_trials_csv(study: optuna.Study, path: Path) -> Path:
    """One row per trial: number, state, value, duration (s), each parameter, where it was pruned, and
    the run directory of each seed (``;``-separated), written atomically."""
    import csv
    import io

    from .io import atomic_write_text

    trials = study.trials
    params = sorted({k for t in trials for k in t.params})
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["number", "state", "value", "duration_s", *params, "pruned_at", "run_dirs"])
    for t in trials:
        dur = (t.datetime_complete - t.datetime_start).total_seconds() if t.datetime_complete and t.datetime_start else ""
        dirs = ";".join(v for k, v in sorted(t.user_attrs.items()) if k.startswith("run_dir_seed"))
        w.writerow([t.number, t.state.name, "" if t.value is None else t.value, dur if dur == "" else round(dur, 1),
                    *[t.params.get(k, "") for k in params], t.user_attrs.get("pruned_at", ""), dirs])
    atomic_write_text(path, buf.getvalue())
    return path

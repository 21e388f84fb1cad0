"""Evaluation: the deterministic policy (and its base alone) from frame 0 on every sequence of the
evaluated splits, batched one world per sequence; per-episode and aggregate metrics as JSON + CSV
(command line: :mod:`tactiskill.evaluate`).

Terminations use the env's evaluation thresholds (curriculum scale 1, i.e. the loosest, as the
kinematic baseline tests); a terminated episode fails every success rate and its error means cover
the frames it executed (:mod:`tactiskill.evaluation.metrics`). Writes ``<run>/eval/``: ``metrics.json``,
``episodes.csv``, ``summary.md``, force plots and a video.
"""

from __future__ import annotations

import copy
import csv
import json
import logging
from pathlib import Path

from omegaconf import DictConfig

from .. import checkpoint as C
from ..envs.factory import make_env, split_ids
from ..io import atomic_path, atomic_write_text
from ..provenance import provenance, read_inputs, read_overrides
from ..policies.factory import base_only, build_policy, load_imitator
from ..policies.actor import actor_from_export
from .metrics import aggregate, matched_metrics
from .rollout import rollout, score

log = logging.getLogger(__name__)
COLUMNS = ("success_kin", "success_tac", "ote_t", "ote_r", "mpjpe", "tip_err", "mtfe", "contact_f1", "peak_safe",
           "safe_tac", "completed", "mpjpe_ref", "tip_err_ref")


def evaluate_policy(cfg: DictConfig, actor, splits, with_base: bool = True, keep_episodes: bool = False) -> dict:
    """Aggregates per split for the policy (and the base alone); optionally the raw episodes."""
    out = {"policy": {}, "base": {}, "matched": {}, "rows": [], "episodes": {}, "models": {}}
    imitator = load_imitator(cfg)
    tau = float(cfg.reward.tau)
    for split in splits:
        env = make_env(cfg=cfg, split=split, eval_mode=True, per_demo=True, seed=int(cfg.seed))
        tasks = {e["id"]: e.get("task", "") for e in split_ids(cfg, split)[0].entries}
        on_env = actor if next(actor.parameters()).device == env.device else copy.deepcopy(actor).to(env.device)
        policy, _, _ = build_policy(cfg, env, imitator, actor=on_env)
        runs = [("policy", policy)] + ([("base", base_only(policy))] if with_base else [])
        split_eps = {}
        for name, pol in runs:
            eps = split_eps[name] = rollout(env, pol)
            rows = score(eps, tau)
            for r in rows:
                r.update({"method": name, "split": split, "task": tasks.get(r["sequence"], "")})
            out[name][split] = aggregate([{k: r[k] for k in (*COLUMNS, "max_err", "return", "steps")} for r in rows])
            out[name][split]["episodes"] = len(rows)  # the sequences: a report pooling configurations weights by it
            out["rows"] += rows
            if keep_episodes:
                out["episodes"][(name, split)] = eps
        if with_base:
            out["matched"][split] = matched(split_eps["policy"], split_eps["base"], tau)
        out["models"][split] = env.mj_model
        env.close()
    return out


def matched(policy_eps, base_eps, tau: float) -> dict:
    """Policy and base means of :data:`~tactiskill.evaluation.metrics.MATCHED` over the frames both executed, per
    sequence (:func:`~tactiskill.evaluation.metrics.matched_metrics`), then over sequences; ``frames``: the mean
    matched length."""
    rows = {"policy": [], "base": []}
    frames = []
    for p, b in zip(policy_eps, base_eps, strict=True):
        if p.sequence != b.sequence:
            raise ValueError(f"matched: policy episode {p.sequence!r} vs base episode {b.sequence!r}")
        mp, mb, t = matched_metrics(p.hands, b.hands, tau)
        rows["policy"].append(mp)
        rows["base"].append(mb)
        frames.append(t)
    return {k: aggregate(v) for k, v in rows.items()} | {"frames": float(sum(frames)) / len(frames)}


def write_results(res: dict, out_dir: Path, cfg: DictConfig, run_dir: Path | None = None) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    payload = {"policy": res["policy"], "base": res["base"], "matched": res.get("matched", {}),
               "reward": cfg.reward.name, "robot": cfg.robot.name,
               "seed": int(cfg.seed), "stage": cfg.algo.stage, "base_kind": cfg.base.kind,
               # the code that evaluated (commit, uncommitted changes) and the run's launch overrides
               "provenance": {**provenance([]), "overrides": read_overrides(run_dir) if run_dir else None},
               "inputs": read_inputs(run_dir)}  # the references the run trained and evaluated on
    atomic_write_text(out_dir / "metrics.json", json.dumps(payload, indent=2))
    rows = res["rows"]
    if rows:
        fields = ["method", "split", "sequence", "task", "steps", "cause", "return", *COLUMNS, "max_err"]
        with atomic_path(out_dir / "episodes.csv") as tmp, tmp.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
    atomic_write_text(out_dir / "summary.md", summary_table(res))


def summary_table(res: dict) -> str:
    """The closing tables (markdown). MPJPE and TipErr (against the human hand) and their ``_ref`` twins
    (against the retargeted robot reference, ~0.3 cm) get three decimals: policy and base can differ by a
    tenth of a millimetre."""
    head = ["method", "split", "SR_kin", "SR_tac", "OTE-t cm", "OTE-r deg", "MPJPE cm", "TipErr cm", "MTFE N",
            "F1", "PeakSafe", "SafeTac", "completed", "MPJPE_ref cm", "TipErr_ref cm"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for method in ("policy", "base"):
        for split, m in res[method].items():
            vals = [f"{100 * m['success_kin']:.1f}%", f"{100 * m['success_tac']:.1f}%", f"{m['ote_t']:.2f}",
                    f"{m['ote_r']:.1f}", f"{m['mpjpe']:.3f}", f"{m['tip_err']:.3f}", f"{m['mtfe']:.2f}",
                    f"{m['contact_f1']:.3f}", f"{100 * m['peak_safe']:.1f}%", f"{100 * m['safe_tac']:.1f}%",
                    f"{100 * m['completed']:.1f}%", f"{m['mpjpe_ref']:.3f}", f"{m['tip_err_ref']:.3f}"]
            lines.append("| " + " | ".join([method, split, *vals]) + " |")
    if res.get("matched"):
        lines += ["", "Over the frames both executed (per sequence, the shorter rollout's length):", "",
                  "| method | split | frames | OTE-t cm | OTE-r deg | MPJPE cm | TipErr cm | MTFE N | F1 |",
                  "|" + "---|" * 9]
        for split, m in res["matched"].items():
            for method in ("policy", "base"):
                v = m[method]
                lines.append(f"| {method} | {split} | {m['frames']:.0f} | {v['ote_t']:.2f} | {v['ote_r']:.1f} | "
                             f"{v['mpjpe']:.3f} | {v['tip_err']:.3f} | {v['mtfe']:.2f} | {v['contact_f1']:.3f} |")
    return "\n".join(lines) + "\n"


def evaluate_run(cfg: DictConfig, run_dir: Path, actor=None, splits=None, video: bool | None = None,
                 with_base: bool = True, out_dir: Path | None = None) -> dict:
    """Evaluate a run (its exported policy unless ``actor`` is given) and write ``<run>/eval``."""
    if actor is None:
        actor = actor_from_export(C.load_export(run_dir))
    splits = list(splits or cfg.experiment.eval_splits)
    video = bool(cfg.experiment.video) if video is None else video
    res = evaluate_policy(cfg, actor, splits, with_base, keep_episodes=True)
    out_dir = out_dir or (run_dir / "eval")
    write_results(res, out_dir, cfg, run_dir)
    from .plots import write_visuals

    res["visuals"] = write_visuals(cfg, res, out_dir, video=video)
    log.info("evaluation:\n%s", summary_table(res))
    return res

"""Evaluation runner: the deterministic policy (and its base alone) from frame 0 on every sequence of
the evaluated splits, batched one world per sequence; per-episode and aggregate metrics as JSON + CSV.

    python -m tactiskill.evaluate run=<run dir> [splits=eval,train] [video=true] [base=true]
    python -m tactiskill.evaluate checkpoint=<policy.pt> [out=<dir>]

Terminations use the env's evaluation thresholds (curriculum scale 1, i.e. the loosest, as the
kinematic baseline tests); a terminated episode fails every success rate and its error means cover
the frames it executed (:mod:`tactiskill.metrics`). Writes ``<run>/eval/``: ``metrics.json``,
``episodes.csv``, ``summary.md``, force plots and a video.
"""

from __future__ import annotations

import csv
import json
import logging
import sys
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from . import checkpoint as C
from .data.io import atomic_path, atomic_write_text
from .envs.factory import make_env
from .evaluation.rollout import rollout, score
from .metrics import aggregate, matched_metrics
from .objectives.policy import actor_from_export

log = logging.getLogger(__name__)
COLUMNS = ("success_kin", "success_tac", "ote_t", "ote_r", "mpjpe", "tip_err", "mtfe", "contact_f1", "peak_safe",
           "safe_tac", "completed")


def _base_only(policy):
    """The composite policy with a zero residual: base -> action."""
    import torch
    from tensordict.nn import TensorDictModule, TensorDictSequential

    from . import keys as K

    base, compose = policy.module[0], policy.module[-1].module  # (base, [gate,] actor, compose)
    zero = TensorDictModule(lambda b: torch.zeros(*b.shape[:-1], compose.dim),
                            in_keys=[K.BASE_ACTION], out_keys=[K.RESIDUAL])
    # a zero residual moves nothing, gate or grip synergy alike (its tactile input is then irrelevant)
    act = TensorDictModule(lambda b, r: compose.unclamped(b, r, None, b.new_zeros(*b.shape[:-1], 5 * compose.h))
                           .clamp(-1.0, 1.0), in_keys=[K.BASE_ACTION, K.RESIDUAL], out_keys=[K.ACTION])
    return TensorDictSequential(base, zero, act)


def evaluate_policy(cfg: DictConfig, actor, splits, with_base: bool = True, keep_episodes: bool = False) -> dict:
    """Aggregates per split for the policy (and the base alone); optionally the raw episodes."""
    from .train import build_policy, load_imitator

    out = {"policy": {}, "base": {}, "matched": {}, "rows": [], "episodes": {}, "models": {}}
    imitator = load_imitator(cfg)
    tau = float(cfg.reward.tau)
    for split in splits:
        env = make_env(cfg=cfg, split=split, eval_mode=True, per_demo=True, seed=int(cfg.seed))
        policy, _, _ = build_policy(cfg, env, imitator, actor=actor)
        runs = [("policy", policy)] + ([("base", _base_only(policy))] if with_base else [])
        split_eps = {}
        for name, pol in runs:
            eps = split_eps[name] = rollout(env, pol)
            rows = score(eps, tau)
            for r in rows:
                r.update({"method": name, "split": split})
            out[name][split] = aggregate([{k: r[k] for k in (*COLUMNS, "max_err", "return", "steps")} for r in rows])
            out["rows"] += rows
            if keep_episodes:
                out["episodes"][(name, split)] = eps
        if with_base:
            out["matched"][split] = matched(split_eps["policy"], split_eps["base"], tau)
        out["models"][split] = env.mj_model
        env.close()
    return out


def matched(policy_eps, base_eps, tau: float) -> dict:
    """Policy and base means of :data:`~tactiskill.metrics.MATCHED` over the frames both executed, per
    sequence (:func:`~tactiskill.metrics.matched_metrics`), then over sequences; ``frames``: the mean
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


def write_results(res: dict, out_dir: Path, cfg: DictConfig) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    payload = {"policy": res["policy"], "base": res["base"], "matched": res.get("matched", {}),
               "reward": cfg.reward.name, "robot": cfg.robot.name,
               "seed": int(cfg.seed), "stage": cfg.algo.stage, "base_kind": cfg.base.kind}
    atomic_write_text(out_dir / "metrics.json", json.dumps(payload, indent=2))
    rows = res["rows"]
    if rows:
        fields = ["method", "split", "sequence", "steps", "cause", "return", *COLUMNS, "max_err"]
        with atomic_path(out_dir / "episodes.csv") as tmp, tmp.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
    atomic_write_text(out_dir / "summary.md", summary_table(res))


def summary_table(res: dict) -> str:
    """The closing tables (markdown). MPJPE and TipErr get three decimals: they are ~0.3 cm here, and
    policy and base can differ by a tenth of a millimetre."""
    head = ["method", "split", "SR_kin", "SR_tac", "OTE-t cm", "OTE-r deg", "MPJPE cm", "TipErr cm", "MTFE N",
            "F1", "PeakSafe", "SafeTac", "completed"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for method in ("policy", "base"):
        for split, m in res[method].items():
            vals = [f"{100 * m['success_kin']:.1f}%", f"{100 * m['success_tac']:.1f}%", f"{m['ote_t']:.2f}",
                    f"{m['ote_r']:.1f}", f"{m['mpjpe']:.3f}", f"{m['tip_err']:.3f}", f"{m['mtfe']:.2f}",
                    f"{m['contact_f1']:.3f}", f"{100 * m['peak_safe']:.1f}%", f"{100 * m['safe_tac']:.1f}%",
                    f"{100 * m['completed']:.1f}%"]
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
    write_results(res, out_dir, cfg)
    from .evaluation.report_plots import write_visuals

    res["visuals"] = write_visuals(cfg, res, out_dir, video=video)
    log.info("evaluation:\n%s", summary_table(res))
    return res


def _parse(argv: list[str]) -> dict[str, str]:
    out = {}
    for a in argv:
        if "=" not in a:
            raise SystemExit(f"evaluate: arguments are key=value (run=, checkpoint=, splits=, video=, base=, out=); got {a!r}")
        k, v = a.split("=", 1)
        if k not in ("run", "checkpoint", "splits", "video", "base", "out"):
            raise SystemExit(f"evaluate: unknown option {k!r}; known: run, checkpoint, splits, video, base, out")
        out[k] = v
    return out


def main(argv=None) -> None:
    logging.basicConfig(level=logging.INFO, format="[%(asctime)s][%(name)s] %(message)s")
    args = _parse(sys.argv[1:] if argv is None else argv)
    if "run" not in args and "checkpoint" not in args:
        raise SystemExit("evaluate: give run=<run dir> or checkpoint=<policy.pt>")
    path = Path(args.get("checkpoint") or args["run"])
    export = C.load_export(path)
    cfg = OmegaConf.create(export["config"])
    run_dir = path if path.is_dir() else path.parent
    splits = args["splits"].split(",") if "splits" in args else None
    video = args["video"].lower() in ("1", "true", "yes") if "video" in args else None
    with_base = args.get("base", "true").lower() in ("1", "true", "yes")
    evaluate_run(cfg, run_dir, splits=splits, video=video, with_base=with_base,
                 out_dir=Path(args["out"]) if "out" in args else None)


if __name__ == "__main__":
    main()

"""Where a trained policy differs from its base: per-step reward terms and fingertip errors by contact.

    python benchmarks/policy_vs_base.py <run dir> [--split train]

Rolls the run's exported policy and its base alone (zero residual) from frame 0 on every sequence of
the split (deterministic, the run's config) and prints, for each: the steps survived, the mean
fingertip error over the frames both survived, split by whether the human finger presses
(F_human > reward.tau) or is free, and the mean simulated force on the pressing frames; then MPJPE and
TipErr as the evaluation computes them (each episode over its own frames) next to the same means over
the frames both survived (an episode one method survives longer also averages its errors over the
harder frames the other never reached); then the mean per-step value of every weighted reward term,
policy vs base, and their totals. A policy that scores
less reward per step than its base on its own objective is not optimising it well.
"""

from __future__ import annotations

import tactiskill  # noqa: F401  (first: its CPU-kernel pin must precede numpy and torch, as in a run)

import argparse
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from tactiskill import checkpoint as C
from tactiskill.envs.factory import make_env
from tactiskill.policies.factory import base_only
from tactiskill.evaluation.rollout import rollout
from tactiskill.evaluation.metrics import mpjpe, tip_err
from tactiskill.policies.actor import actor_from_export
from tactiskill.policies.factory import build_policy, load_imitator


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", type=Path)
    ap.add_argument("--split", default="train")
    args = ap.parse_args()
    torch.set_num_threads(1)
    export = C.load_export(args.run)
    cfg = OmegaConf.create(export["config"])
    tau = float(cfg.reward.tau)
    env = make_env(cfg=cfg, split=args.split, eval_mode=True, per_demo=True, seed=int(cfg.seed))
    policy, _, _ = build_policy(cfg, env, load_imitator(cfg), actor=actor_from_export(export))
    terms = env.base_env.reward.active_terms
    eps = {"policy": rollout(env, policy), "base": rollout(env, base_only(policy))}
    steps = {name: np.array([e.steps for e in ep], dtype=float) for name, ep in eps.items()}
    term_means = {name: {t: float(np.average([e.terms[t] for e in ep], weights=steps[name])) for t in terms}
                  for name, ep in eps.items()}
    pooled = {k: [] for k in ("policy_press", "base_press", "policy_free", "base_free")}
    kin = {k: [] for k in ("mpjpe", "tip_err", "mpjpe_common", "tip_err_common")}
    for p, b in zip(eps["policy"], eps["base"]):
        t = min(p.steps, b.steps)
        line = [f"{p.sequence:<22} steps {p.steps:4d} / {b.steps:4d}"]
        for name, ep in (("policy", p), ("base", b)):
            err = np.concatenate([np.linalg.norm(h.tip_pos[:t] - h.tip_pos_ref[:t], axis=-1) for h in ep.hands], 1)
            on = np.concatenate([h.f_gt[:t] > tau for h in ep.hands], 1)
            pooled[f"{name}_press"].append(err[on])
            pooled[f"{name}_free"].append(err[~on])
            f = np.concatenate([h.f_sim[:t] for h in ep.hands], 1)[on]
            line.append(f"{name} tips {1e3 * err[on].mean() if on.any() else float('nan'):5.1f} pressing / "
                        f"{1e3 * err[~on].mean():5.1f} free mm, F_sim pressing {f.mean() if on.any() else float('nan'):.2f} N")
        print("  ".join(line))
        for suffix, frames in (("", None), ("_common", t)):  # own frames (as the evaluation), shared frames
            (p_mpjpe, p_tip), (b_mpjpe, b_tip) = (_kinematic(e, frames or e.steps) for e in (p, b))
            kin["mpjpe" + suffix].append((p_mpjpe, b_mpjpe))
            kin["tip_err" + suffix].append((p_tip, b_tip))
    mm = {k: 1e3 * np.concatenate(v).mean() for k, v in pooled.items()}
    print(f"all sequences: fingertip error pressing {mm['policy_press']:.2f} vs {mm['base_press']:.2f} mm, "
          f"free {mm['policy_free']:.2f} vs {mm['base_free']:.2f} mm (policy vs base)")
    for k, v in kin.items():
        pol, bas = np.mean(v, 0)
        print(f"{k:<15} {pol:.3f} vs {bas:.3f} cm (policy vs base{', frames both survived' if 'common' in k else ''})")
    print(f"{'term':<16} {'policy':>8} {'base':>8}")
    for t in terms:
        print(f"{t:<16} {term_means['policy'][t]:8.3f} {term_means['base'][t]:8.3f}")
    print(f"{'total':<16} {sum(term_means['policy'].values()):8.3f} {sum(term_means['base'].values()):8.3f}")


def _kinematic(ep, t: int) -> tuple[float, float]:
    """(MPJPE, TipErr) in cm of an episode over its first ``t`` frames, averaged over hands."""
    return (float(np.mean([mpjpe(h.joint_pos[:t], h.joint_pos_ref[:t]) for h in ep.hands])),
            float(np.mean([tip_err(h.tip_pos[:t], h.tip_pos_ref[:t]) for h in ep.hands])))


if __name__ == "__main__":
    main()

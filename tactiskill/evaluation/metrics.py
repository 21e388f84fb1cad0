"""The paper's evaluation metrics (§5.1), pure functions on one episode's arrays, in its units.

Inputs are in SI (m, wxyz quaternions, N); outputs in cm, degrees and N. T is the number of evaluated
frames. For an episode that ended early (a terminated rollout) the error means cover the frames it
executed (its partial trajectory); the episode still counts as failed in every success rate, so an
early failure can lower an error mean but never raises a success rate (see :func:`episode_criteria`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

KIN_THRESH = {"ote_r": 30.0, "ote_t": 3.0, "mpjpe": 8.0, "tip_err": 6.0}  # deg, cm, cm, cm
TAC_THRESH = {"mtfe": 3.0, "contact_f1": 0.3}  # N, -
SAFE_N = 3.0  # N, PeakSafe@3N / SafeTac@3N


def _arr(x, ndim: int, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != ndim:
        raise ValueError(f"{name}: expected {ndim} dims, got shape {a.shape}")
    return a


def ote_t(obj_pos, obj_pos_ref) -> float:
    """OTE-t = mean_t ||p_t - p_ref_t||, in cm. Inputs [T, 3] in m."""
    p, r = _arr(obj_pos, 2, "obj_pos"), _arr(obj_pos_ref, 2, "obj_pos_ref")
    return float(np.linalg.norm(p - r, axis=-1).mean() * 100.0)


def ote_r(obj_quat, obj_quat_ref) -> float:
    """OTE-r = mean_t 2·acos(|<q_t, q_ref_t>|), in degrees. Inputs [T, 4], wxyz (normalised here)."""
    q, r = _arr(obj_quat, 2, "obj_quat"), _arr(obj_quat_ref, 2, "obj_quat_ref")
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    r = r / np.linalg.norm(r, axis=-1, keepdims=True)
    dot = np.clip(np.abs((q * r).sum(-1)), 0.0, 1.0)
    return float(np.degrees(2.0 * np.arccos(dot)).mean())


def mpjpe(joint_pos, joint_pos_ref) -> float:
    """MPJPE = mean_{t,j} ||x_tj - x_ref_tj||, in cm. Inputs [T, J, 3] in m."""
    x, r = _arr(joint_pos, 3, "joint_pos"), _arr(joint_pos_ref, 3, "joint_pos_ref")
    return float(np.linalg.norm(x - r, axis=-1).mean() * 100.0)


def tip_err(tip_pos, tip_pos_ref) -> float:
    """TipErr = mean_{t,i} ||tip_ti - tip_ref_ti|| over the 5 fingertips, in cm. Inputs [T, 5, 3] in m."""
    x, r = _arr(tip_pos, 3, "tip_pos"), _arr(tip_pos_ref, 3, "tip_pos_ref")
    if x.shape[1] != 5:
        raise ValueError(f"tip_pos: expected 5 fingertips, got shape {x.shape}")
    return float(np.linalg.norm(x - r, axis=-1).mean() * 100.0)


def mtfe(f_sim, f_gt) -> float:
    """MTFE = mean_{t,i} |f_sim_ti - f_gt_ti|, in N. Inputs [T, F] in N."""
    a, b = _arr(f_sim, 2, "f_sim"), _arr(f_gt, 2, "f_gt")
    return float(np.abs(a - b).mean())


def max_err(f_sim, f_gt) -> float:
    """MaxErr = max_{t,i} |f_sim_ti - f_gt_ti|, in N. Inputs [T, F] in N."""
    a, b = _arr(f_sim, 2, "f_sim"), _arr(f_gt, 2, "f_gt")
    return float(np.abs(a - b).max())


def contact_f1(f_sim, f_gt, tau_c: float = 0.3) -> float:
    """F1 of the binarised contact states c = f > tau_c over all (t, i) pairs, the human (f_gt) being the
    reference: F1 = 2·TP / (2·TP + FP + FN). 1.0 when neither has any contact; 0.0 when exactly one has
    none."""
    s, g = _arr(f_sim, 2, "f_sim") > tau_c, _arr(f_gt, 2, "f_gt") > tau_c
    if not s.any() and not g.any():
        return 1.0
    if not s.any() or not g.any():
        return 0.0
    tp = float((s & g).sum())
    return 2.0 * tp / (2.0 * tp + float((s & ~g).sum()) + float((~s & g).sum()))


@dataclass
class HandTrace:
    """One hand's evaluated trajectory (T frames): simulated and reference quantities in SI units."""

    obj_pos: np.ndarray
    obj_pos_ref: np.ndarray
    obj_quat: np.ndarray
    obj_quat_ref: np.ndarray
    joint_pos: np.ndarray  # [T, J, 3] the hand's bodies (HAND_BODIES: every link but the wrist)
    joint_pos_ref: np.ndarray  # the robot reference's (retargeted) bodies
    tip_pos: np.ndarray  # [T, 5, 3]
    tip_pos_ref: np.ndarray
    f_sim: np.ndarray  # [T, 5]
    f_gt: np.ndarray  # [T, 5]
    joint_pos_human: np.ndarray  # [T, J, 3] the human keypoint each body stands for (HUMAN_KEYPOINT)
    tip_pos_human: np.ndarray  # [T, 5, 3] the human fingertips


def hand_metrics(tr: HandTrace, tau_c: float = 0.3) -> dict[str, float]:
    """MPJPE and TipErr against the human hand (the paper's), ``*_ref`` against the robot reference."""
    return {"ote_t": ote_t(tr.obj_pos, tr.obj_pos_ref), "ote_r": ote_r(tr.obj_quat, tr.obj_quat_ref),
            "mpjpe": mpjpe(tr.joint_pos, tr.joint_pos_human), "tip_err": tip_err(tr.tip_pos, tr.tip_pos_human),
            "mpjpe_ref": mpjpe(tr.joint_pos, tr.joint_pos_ref), "tip_err_ref": tip_err(tr.tip_pos, tr.tip_pos_ref),
            "mtfe": mtfe(tr.f_sim, tr.f_gt), "max_err": max_err(tr.f_sim, tr.f_gt),
            "contact_f1": contact_f1(tr.f_sim, tr.f_gt, tau_c)}


def episode_criteria(per_hand: list[dict[str, float]], completed: bool) -> dict[str, bool]:
    """Success flags of one episode from its per-hand metrics (every hand must pass, bimanual).

    kinematic: OTE-r <= 30 deg, OTE-t <= 3 cm, MPJPE <= 8 cm, TipErr <= 6 cm;
    tactile: kinematic and MTFE <= 3 N and contact F1 >= 0.3;
    peak_safe: MaxErr < 3 N (PeakSafe@3N); safe_tac: tactile and MaxErr < 3 N (SafeTac@3N).
    A terminated episode (``completed`` False) fails the success rates (and so SafeTac); PeakSafe, as the
    paper defines it, is MaxErr alone, over the frames the episode executed."""
    kin = completed and all(all(m[k] <= v for k, v in KIN_THRESH.items()) for m in per_hand)
    tac = kin and all(m["mtfe"] <= TAC_THRESH["mtfe"] and m["contact_f1"] >= TAC_THRESH["contact_f1"] for m in per_hand)
    peak = all(m["max_err"] < SAFE_N for m in per_hand)
    return {"success_kin": kin, "success_tac": tac, "peak_safe": peak, "safe_tac": tac and peak}


def _hand_mean(per: list[dict[str, float]], keys) -> dict[str, float]:
    return {k: float(np.mean([m[k] for m in per])) for k in keys}


def episode_metrics(traces: list[HandTrace], completed: bool, tau_c: float = 0.3) -> dict[str, float]:
    """Per-episode row: metrics averaged over hands (max over hands for max_err) plus success flags."""
    per = [hand_metrics(t, tau_c) for t in traces]
    row = _hand_mean(per, per[0])
    row["max_err"] = float(max(m["max_err"] for m in per))
    row.update({k: float(v) for k, v in episode_criteria(per, completed).items()})
    row["completed"] = float(completed)
    return row


MATCHED = ("ote_t", "ote_r", "mpjpe", "tip_err", "mpjpe_ref", "tip_err_ref", "mtfe", "contact_f1")  # per-frame means


def truncated(tr: HandTrace, frames: int) -> HandTrace:
    """The first ``frames`` frames of a trace."""
    return HandTrace(*(getattr(tr, f.name)[:frames] for f in fields(HandTrace)))


def matched_metrics(a: list[HandTrace], b: list[HandTrace], tau_c: float = 0.3) -> tuple[dict, dict, int]:
    """The error and tactile means (:data:`MATCHED`) of two rollouts of one sequence (per hand traces,
    averaged over hands) over the frames both executed, and that frame count. The episode means of
    :func:`episode_metrics` cover each rollout's own frames, so a rollout that survives into the hard
    part of a sequence is averaged over frames the one that failed early never reached; this compares
    the two on the same frames."""
    if len(a) != len(b):
        raise ValueError(f"matched_metrics: {len(a)} hand traces vs {len(b)}")
    t = min(len(tr.obj_pos) for tr in (*a, *b))
    if t < 1:
        raise ValueError("matched_metrics: a rollout has no frames")
    ma, mb = (_hand_mean([hand_metrics(truncated(tr, t), tau_c) for tr in traces], MATCHED) for traces in (a, b))
    return ma, mb, t


def aggregate(rows: list[dict[str, float]]) -> dict[str, float]:
    """Means over episodes: success flags become rates (SR_kin, SR_tac, PeakSafe@3N, SafeTac@3N)."""
    if not rows:
        raise ValueError("aggregate: no episodes")
    keys = [k for k in rows[0] if isinstance(rows[0][k], (int, float))]
    return {k: float(np.mean([r[k] for r in rows])) for k in keys}

"""12 -> 6 DoF retargeting for the real (coupled) Inspire hand (paper appendix).

The real hand has 6 actuators; its 12 joints follow them through the mimic couplings
(q_child = mult · q_driver + offset). Given a simulated 12-DoF trajectory q12 [T, 12], the 6-D command
trajectory q6 [T, 6] (actuator order) is initialised by the anchor map Psi (each actuator's driven
joint) and refined with Adam on the whole trajectory at once, minimising the paper's objective

    L = E_t[ w_pos · sum_f ||tip_f(expand(q6_t)) - tip_f(q12_t)||_2      (five fingertips, m, unsquared)
           + w_anchor · ||q6_t - Psi(q12_t)||^2                         (rad^2)
           + w_smooth · ||q6_{t+1} - q6_t||^2 ]                          (rad^2, t < T)

with q6 kept inside the actuators' joint limits; defaults w = 50 / 20 / 10, lr 0.01, 100 iterations.
The Euclidean norm is taken as sqrt(d^2 + eps^2) with eps = 1 µm, so its gradient stays finite at a
fingertip that already matches.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..retarget.kinematics import hand_kinematics
from ..sim.inspire.tables import ACTUATED_JOINTS, FINGERS, actuated_limits, joint_rows


@dataclass
class Retarget6Config:
    w_pos: float = 50.0
    w_anchor: float = 20.0
    w_smooth: float = 10.0
    lr: float = 0.01
    iters: int = 100
    eps: float = 1e-6  # m, smoothing of the fingertip distance at 0


class CoupledHand:
    """Expansion of 6 actuator angles to the 12 joints (chain order) and fingertip FK."""

    def __init__(self, side: str):
        self.kin = hand_kinematics(side)
        rows = {r.name: r for r in joint_rows(side)}
        names = self.kin.joint_names
        self.names = names
        self.anchor_idx = torch.tensor([names.index(j) for j in ACTUATED_JOINTS])
        src, mult, off = [], [], []
        for n in names:
            r = rows[n]
            driver = r.mimic_of or n
            src.append(ACTUATED_JOINTS.index(driver))
            mult.append(r.mimic_mult if r.mimic_of else 1.0)
            off.append(r.mimic_offset if r.mimic_of else 0.0)
        self.src, self.mult, self.off = torch.tensor(src), torch.tensor(mult), torch.tensor(off)
        lo, hi = actuated_limits(side)
        self.lower, self.upper = torch.tensor(lo), torch.tensor(hi)

    def expand(self, q6: torch.Tensor) -> torch.Tensor:
        return q6[..., self.src] * self.mult + self.off

    def tips(self, q12: torch.Tensor) -> torch.Tensor:
        mats = self.kin.local_all(q12)
        return torch.stack([mats[f][:, :3, 3] for f in self.kin.tip_frames], 1)

    def anchor(self, q12: torch.Tensor) -> torch.Tensor:
        return q12[..., self.anchor_idx]


def retarget_12_to_6(q12: np.ndarray, side: str, joint_order: list[str] | None = None,
                     cfg: Retarget6Config | None = None) -> tuple[np.ndarray, dict]:
    """q12 [T, 12] (in ``joint_order``, default the chain's) -> q6 [T, 6] and a report: fingertip errors (mm)
    of the anchor initialisation and of the optimised result, mean and max over the trajectory, overall and
    per finger (thumb, index, middle, ring, pinky), and the mean squared step (smoothness, rad^2)."""
    cfg = cfg or Retarget6Config()
    hand = CoupledHand(side)
    q12 = np.asarray(q12, dtype=np.float32)
    if q12.ndim != 2 or q12.shape[1] != 12 or len(q12) == 0 or not np.all(np.isfinite(q12)):
        raise ValueError(f"retarget_12_to_6: q12 must be a finite, non-empty [T, 12] array, got shape {q12.shape}")
    if joint_order is not None:
        q12 = q12[:, [list(joint_order).index(n) for n in hand.names]]
    target = torch.as_tensor(q12)
    with torch.no_grad():
        tips_ref = hand.tips(target)
    anchor = hand.anchor(target).clamp(hand.lower, hand.upper)
    q6 = anchor.clone().requires_grad_(True)
    opt = torch.optim.Adam([q6], lr=cfg.lr)
    eps2 = float(cfg.eps) ** 2

    def loss_of(q):
        dist = ((hand.tips(hand.expand(q)) - tips_ref).pow(2).sum(-1) + eps2).sqrt()  # [T, 5] m
        per_t = cfg.w_pos * dist.sum(-1) + cfg.w_anchor * (q - anchor).pow(2).sum(-1)  # [T]
        smooth = (q[1:] - q[:-1]).pow(2).sum(-1).sum() if len(q) > 1 else q.sum() * 0
        return (per_t.sum() + cfg.w_smooth * smooth) / len(q)

    def tip_err(q) -> dict:
        with torch.no_grad():
            d = torch.linalg.norm(hand.tips(hand.expand(q)) - tips_ref, dim=-1) * 1000.0  # [T, 5] mm
        return {"mean": float(d.mean()), "max": float(d.max()),
                "per_finger": {f: {"mean": float(d[:, i].mean()), "max": float(d[:, i].max())} for i, f in enumerate(FINGERS)}}

    before = tip_err(anchor)
    for _ in range(int(cfg.iters)):
        loss = loss_of(q6)
        opt.zero_grad()
        loss.backward()
        opt.step()
        with torch.no_grad():
            q6.clamp_(hand.lower, hand.upper)
    out = q6.detach()
    after = tip_err(out)
    step = lambda q: float((q[1:] - q[:-1]).pow(2).sum(-1).mean()) if len(q) > 1 else 0.0
    report = {"tip_err_mm_before": before["mean"], "tip_err_mm_max_before": before["max"], "tip_err_mm_after": after["mean"],
              "tip_err_mm_max_after": after["max"], "per_finger_before": before["per_finger"],
              "per_finger_after": after["per_finger"], "smooth_before": step(anchor), "smooth_after": step(out)}
    return out.numpy(), report


def format_report(side: str, rep: dict) -> str:
    """The report of :func:`retarget_12_to_6` as lines: overall, then per finger, before -> after (mm)."""
    lines = [f"{side} hand: fingertip error {rep['tip_err_mm_before']:.2f} -> {rep['tip_err_mm_after']:.2f} mm mean, "
             f"{rep['tip_err_mm_max_before']:.2f} -> {rep['tip_err_mm_max_after']:.2f} mm max; "
             f"smoothness {rep['smooth_before']:.5f} -> {rep['smooth_after']:.5f} rad^2"]
    for f in FINGERS:
        b, a = rep["per_finger_before"][f], rep["per_finger_after"][f]
        lines.append(f"  {f:<7} {b['mean']:6.2f} -> {a['mean']:6.2f} mm mean, {b['max']:6.2f} -> {a['max']:6.2f} mm max")
    return "\n".join(lines)

"""12 -> 6 DoF retargeting for the real (coupled) Inspire hand (paper appendix).

The real hand has 6 actuators; its 12 joints follow them through the mimic couplings
(q_child = mult · q_driver + offset). Given a simulated 12-DoF trajectory q12 [T, 12], the 6-D command
trajectory q6 [T, 6] (actuator order) is initialised by the anchor map Psi (each actuator's driven
joint) and refined with Adam on the whole trajectory at once:

    L = w_pos · mean_t,i ||tip_i(expand(q6_t)) - tip_i(q12_t)||^2      (fingertips, m^2)
      + w_anchor · mean_t ||q6_t - Psi(q12_t)||^2                        (rad^2)
      + w_smooth · mean_t ||q6_{t+1} - q6_t||^2                           (rad^2)

with q6 kept inside the actuators' joint limits; defaults w = 50 / 20 / 10, lr 0.01, 100 iterations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..sim.inspire.tables import ACTUATED_JOINTS, actuated_limits, joint_rows
from ..retarget.kinematics import hand_kinematics


@dataclass
class Retarget6Config:
    w_pos: float = 50.0
    w_anchor: float = 20.0
    w_smooth: float = 10.0
    lr: float = 0.01
    iters: int = 100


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
    """q12 [T, 12] (in ``joint_order``, default the chain's) -> q6 [T, 6] and a report of fingertip
    errors (mm, mean and max) of the anchor initialisation and of the optimised result, and the
    mean squared step (smoothness, rad^2)."""
    cfg = cfg or Retarget6Config()
    hand = CoupledHand(side)
    q12 = np.asarray(q12, dtype=np.float32)
    if q12.ndim != 2 or q12.shape[1] != 12 or not np.all(np.isfinite(q12)):
        raise ValueError(f"retarget_12_to_6: q12 must be a finite [T, 12] array, got shape {q12.shape}")
    if joint_order is not None:
        q12 = q12[:, [list(joint_order).index(n) for n in hand.names]]
    target = torch.as_tensor(q12)
    with torch.no_grad():
        tips_ref = hand.tips(target)
    anchor = hand.anchor(target).clamp(hand.lower, hand.upper)
    q6 = anchor.clone().requires_grad_(True)
    opt = torch.optim.Adam([q6], lr=cfg.lr)

    def losses(q):
        pos = (hand.tips(hand.expand(q)) - tips_ref).pow(2).sum(-1).mean()
        anc = (q - anchor).pow(2).sum(-1).mean()
        smooth = (q[1:] - q[:-1]).pow(2).sum(-1).mean() if len(q) > 1 else q.sum() * 0
        return pos, anc, smooth

    def tip_err(q):
        with torch.no_grad():
            d = torch.linalg.norm(hand.tips(hand.expand(q)) - tips_ref, dim=-1) * 1000.0
        return float(d.mean()), float(d.max())

    before = tip_err(anchor)
    for _ in range(int(cfg.iters)):
        pos, anc, smooth = losses(q6)
        loss = cfg.w_pos * pos + cfg.w_anchor * anc + cfg.w_smooth * smooth
        opt.zero_grad()
        loss.backward()
        opt.step()
        with torch.no_grad():
            q6.clamp_(hand.lower, hand.upper)
    out = q6.detach()
    after = tip_err(out)
    step = lambda q: float((q[1:] - q[:-1]).pow(2).sum(-1).mean()) if len(q) > 1 else 0.0
    report = {"tip_err_mm_before": before[0], "tip_err_mm_max_before": before[1], "tip_err_mm_after": after[0],
              "tip_err_mm_max_after": after[1], "smooth_before": step(anchor), "smooth_after": step(out)}
    return out.numpy(), report

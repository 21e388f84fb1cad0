"""Penalties on the policy mean that the PPO update adds to its loss: the action-box bounds loss and the
residual prior."""

from __future__ import annotations

import torch
from torch import nn

from .. import keys as K
from ..policies.compose import ComposeAction, finger_weights_to_dims


def _coef(name: str, value: float) -> float:
    value = float(value)
    if not value >= 0.0:
        raise ValueError(f"algo.{name} must be >= 0, got {value}")
    return value


class BoundsLoss(nn.Module):
    """Penalty on the policy mean's composed command leaving the action box: sum over dims of
    relu(|base + scale * mu| - 1)^2, batch mean (the kinematic baseline's rl_games ``bounds_loss``, on the
    composed action), weighted by ``coef`` (``algo.bounds_loss_coef``) in the update. Without it, residual
    means at a clamped joint feel no gradient back and drift outward, then hold the finger at its limit
    when the reference moves away."""

    def __init__(self, compose: ComposeAction, coef: float = 1.0):
        super().__init__()
        self.compose, self.coef = compose, _coef("bounds_loss_coef", coef)

    def forward(self, base_action: torch.Tensor, mu: torch.Tensor, weight: torch.Tensor | None = None
                ) -> tuple[torch.Tensor, torch.Tensor]:
        """(loss, fraction of mean command dims outside the box) for the mean residual ``mu`` (gated by
        ``weight`` as the policy composed it, see :class:`~tactiskill.policies.compose.ContactGate`)."""
        excess = (self.compose.unclamped(base_action, mu, weight).abs() - 1.0).clamp(min=0.0)
        return excess.pow(2).sum(-1).mean(), (excess > 0).float().mean()


class ResidualPrior(nn.Module):
    """The residual prior sum_d w_d mu_d^2 (batch mean), weighted by ``coef`` (``algo.residual_l2_coef``;
    0: off) in the update: ``gate="all"`` weighs every residual dim 1; ``gate="free"`` only the joints of
    fingers the human is not pressing with (F_human < ``tau``), so free fingers follow the base while the
    contact fingers stay free to press (wrist dims always 1)."""

    GATES = ("all", "free")

    def __init__(self, joint_finger: torch.Tensor, num_hands: int, wrist: bool, gate: str, tau: float, coef: float):
        super().__init__()
        if gate not in self.GATES:
            raise KeyError(f"algo.residual_l2_gate: unknown {gate!r}; choose one of {self.GATES}")
        self.register_buffer("joint_finger", torch.as_tensor(joint_finger, dtype=torch.long))
        self.h, self.wrist, self.gate, self.tau = int(num_hands), bool(wrist), gate, float(tau)
        self.coef = _coef("residual_l2_coef", coef)

    def forward(self, td, mu: torch.Tensor) -> torch.Tensor:
        sq = mu.pow(2)
        if self.gate == "all":
            return sq.sum(-1).mean()
        free = (td.get(K.TACTILE_TARGET).reshape(*mu.shape[:-1], self.h, 5) < self.tau).to(mu.dtype)
        w = finger_weights_to_dims(free, self.joint_finger, self.wrist)
        return (w * sq).sum(-1).mean()

"""Action composition: a frozen base command plus a learned, scaled residual (paper §4.2, ManipTrans §2b-2c).

    base_action  = base(td)                                  # replay | imitator | zero (stage 1)
    residual     ~ N(mu(norm(observation) ++ base_action), sigma)   # state-independent sigma
    action       = clip([base_fingers + s_f * g * residual_fingers,   # g: the contact gate (or 1)
                         base_wrist + s_w * residual_wrist], -1, 1)  # wrist part only with residual.wrist
    command      = base_action + lowpass(action - base_action)   # residual.smoothing > 0

The actor reads only ``observation`` (never a privileged key) and the base action; the critic reads
``critic_observation``. The residual head starts near zero (last layer gain ``init_gain``) so the
composite policy starts as its base.
"""

from __future__ import annotations

import torch
from torch import nn

from .. import keys as K


class ComposeAction(nn.Module):
    """action = base (+) scaled residual; residual dims are 12 (fingers) or 18 (+ wrist) per hand.

    An optional per-dim ``weight`` (``[..., residual dims]``, see :class:`ContactGate`) multiplies the
    residual before it is added. The env-facing ``forward`` reads :attr:`in_keys`: base action, residual,
    then the gate weight if ``gated``."""

    def __init__(self, num_hands: int, finger_scale: float, wrist_scale: float, wrist: bool, gated: bool = False):
        super().__init__()
        self.h, self.fs, self.ws, self.wrist = num_hands, float(finger_scale), float(wrist_scale), bool(wrist)
        self.gated = bool(gated)

    @property
    def dim(self) -> int:
        """Residual dims: 12 or 18 per hand."""
        return residual_dim(self.h, self.wrist)

    @property
    def in_keys(self) -> list[str]:
        return [K.BASE_ACTION, K.RESIDUAL] + ([K.RESIDUAL_GATE] if self.gated else [])

    def forward(self, base_action: torch.Tensor, residual: torch.Tensor, *weight: torch.Tensor) -> torch.Tensor:
        return self.unclamped(base_action, residual, weight[0] if self.gated else None).clamp(-1.0, 1.0)

    def unclamped(self, base_action: torch.Tensor, residual: torch.Tensor, weight: torch.Tensor | None = None
                  ) -> torch.Tensor:
        """base (+) scaled (and gated) residual before the clamp to the action box [-1, 1]."""
        lead = base_action.shape[:-1]
        if weight is not None:
            residual = residual * weight
        base = base_action.reshape(*lead, self.h, 18)
        res = residual.reshape(*lead, self.h, 18 if self.wrist else 12)
        fingers = base[..., :12] + self.fs * res[..., :12]
        wrist = base[..., 12:] + self.ws * res[..., 12:] if self.wrist else base[..., 12:]
        return torch.cat([fingers, wrist], -1).reshape(*lead, self.h * 18)


GATES = ("none", "contact")  # algo.residual.gate


def restarted(state: torch.Tensor | None, like: torch.Tensor, is_init: torch.Tensor) -> torch.Tensor:
    """Per-world collection state (one row per world) for this step: zeros where ``is_init`` (broadcast to
    it) marks a world's first step after a reset, and everywhere when the batch shape has changed."""
    if state is None or state.shape != like.shape:
        return torch.zeros_like(like)
    return torch.where(is_init, torch.zeros_like(state), state)


class ResidualLowPass(nn.Module):
    """The residual part of the command low-passed before it reaches the servos (``algo.residual.smoothing``
    = a in [0, 1)): r_t = a r_{t-1} + (1 - a)(action_t - base_t), command = clip(base_t + r_t, -1, 1), so the
    base's own command is not filtered. The filter restarts where ``is_init`` marks a world's first step after
    a reset. Its state is collection state (one row per world), not part of any checkpoint; it restarts when
    the batch shape changes."""

    def __init__(self, alpha: float):
        super().__init__()
        if not 0.0 <= float(alpha) < 1.0:
            raise ValueError(f"algo.residual.smoothing must be in [0, 1) (0: off), got {alpha}")
        self.alpha = float(alpha)
        self.state: torch.Tensor | None = None

    def forward(self, action: torch.Tensor, base_action: torch.Tensor, is_init: torch.Tensor) -> torch.Tensor:
        a = action.clamp(-1.0, 1.0)
        prev = restarted(self.state, a, is_init)
        self.state = self.alpha * prev + (1.0 - self.alpha) * (a - base_action)
        return (base_action + self.state).clamp(-1.0, 1.0)


def finger_weights_to_dims(w: torch.Tensor, joint_finger: torch.Tensor, wrist: bool) -> torch.Tensor:
    """Per-finger weights ``[..., H, 5]`` as per-residual-dim weights ``[..., H * (12 | 18)]``: each joint
    takes its finger's weight, wrist dims 1."""
    w = w[..., joint_finger]  # [..., H, 12]
    if wrist:
        w = torch.cat([w, w.new_ones(*w.shape[:-1], 6)], -1)
    return w.flatten(-2)


class ContactGate(nn.Module):
    """Per-dim weight of the residual from the demonstration's contact signals (``algo.residual.gate``):
    a finger's joints get weight 1 while the human presses with it (F_human > ``tau``) or its human
    fingertip is within ``distance`` of the object, 0 otherwise (they follow the base exactly); wrist dims
    always 1. Both signals come from the demonstration (the human force reference the actor observes and
    the human fingertip-object distance), not from simulator state."""

    def __init__(self, joint_finger: torch.Tensor, num_hands: int, wrist: bool, tau: float, distance: float):
        super().__init__()
        if not float(distance) >= 0.0:
            raise ValueError(f"algo.residual.gate_distance must be >= 0 (m), got {distance}")
        self.register_buffer("joint_finger", torch.as_tensor(joint_finger, dtype=torch.long))
        self.h, self.wrist = int(num_hands), bool(wrist)
        self.tau, self.distance = float(tau), float(distance)

    def forward(self, tactile_target: torch.Tensor, tip_distance: torch.Tensor) -> torch.Tensor:
        lead = tactile_target.shape[:-1]
        f = tactile_target.reshape(*lead, self.h, 5)
        d = tip_distance.reshape(*lead, self.h, 5)
        on = ((f > self.tau) | (d < self.distance)).to(f.dtype)
        return finger_weights_to_dims(on, self.joint_finger, self.wrist)


def residual_dim(num_hands: int, wrist: bool) -> int:
    return num_hands * (18 if wrist else 12)

"""The force-seeking replay's control law (``base=force``), in the env's layer so that both the frozen base
(:class:`tactiskill.policies.bases.ForceBase`) and the grasp search that rolls it out
(``dataset.grasp_search.base=force``) run the same law.

Each finger's flexion joints get an offset o_i (rad) that integrates the force error while the human presses
with that finger (F_human,i > ``tau``):

    o_i <- clip(o_i + gain * (min(F_human,i, ceiling_i) - F_i), min_offset, max_offset)   while pressing
    o_i <- o_i moved toward 0 by release * max_offset                                       otherwise

F_i is the finger's measured force (``f_sim``: the sum of its touch pads, what the real hand's FORCE_ACT
reports per actuator). The ceiling models the real hand's FORCE_SET (a position target that stops at a
per-finger force): about 7 N per finger and 13 N for the thumb (fact sheet §2.5). The command is the
posture's flexion plus the offset, and the thumb's yaw (not a flexion joint) from the command reference.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch

from .tracking_env import replay_command


def force_settings(base_cfg) -> dict:
    """The force base's settings from its config node: ``conf/base/force.yaml`` but for ``kind`` and ``checkpoint``
    (a misspelt one fails where they are passed on)."""
    return {k: v for k, v in base_cfg.items() if k not in ("kind", "checkpoint")}


@dataclass(frozen=True)
class ForceSeek:
    gain: float  # rad of flexion per N of force error and control step
    ceiling: float  # N, a finger's force limit
    thumb_ceiling: float  # N, the thumb's
    tau: float  # N, the human presses with a finger above this force
    max_offset: float  # rad, the largest flexion past the posture
    release: float  # of max_offset per step, how fast the offset goes when the human lets go
    min_offset: float = 0.0  # rad (<= 0), the most a finger may open from the posture

    def __post_init__(self):
        for name in ("gain", "ceiling", "thumb_ceiling", "max_offset"):
            if not float(getattr(self, name)) > 0.0:
                raise ValueError(f"base.{name} must be > 0, got {getattr(self, name)}")
        if not -float(self.max_offset) <= float(self.min_offset) <= 0.0:
            raise ValueError(f"base.min_offset must be in [-max_offset, 0], got {self.min_offset}")
        if not 0.0 < float(self.release) <= 1.0:
            raise ValueError(f"base.release must be in (0, 1] (a fraction of max_offset per step), got {self.release}")

    def to_dict(self) -> dict:
        return {k: float(v) for k, v in asdict(self).items()}

    def ceilings(self, device=None) -> torch.Tensor:
        """[5] the force ceiling of each finger, thumb to pinky."""
        return torch.tensor([float(self.thumb_ceiling)] + [float(self.ceiling)] * 4, device=device)

    def offset(self, o: torch.Tensor, f_ref: torch.Tensor, f: torch.Tensor, ceilings: torch.Tensor) -> torch.Tensor:
        """The next offset [n, H, 5] from the current one, the human's force of the next frame and the measured one."""
        pressing = f_ref > float(self.tau)
        seek = (o + float(self.gain) * (torch.minimum(f_ref, ceilings) - f)).clamp(float(self.min_offset), float(self.max_offset))
        return torch.where(pressing, seek, o.sign() * (o.abs() - float(self.release) * float(self.max_offset)).clamp(min=0.0))

    @staticmethod
    def command(posture: torch.Tensor, q_cmd: torch.Tensor, offset: torch.Tensor, joint_finger: torch.Tensor,
                flex_mask: torch.Tensor, lower: torch.Tensor, upper: torch.Tensor) -> torch.Tensor:
        """The finger command [n, H * 18]: the posture's flexion joints plus their finger's offset, the thumb's yaw
        from the command reference (equal to the posture's unless the grasp search turned it)."""
        q = torch.where(flex_mask > 0, posture, q_cmd) + offset[..., joint_finger] * flex_mask
        return replay_command(q, lower, upper)

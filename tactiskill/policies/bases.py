"""Frozen bases the residual corrects: PD replay of the retargeted reference, the force-seeking replay
(``base=force``), a zero command (stage 1), or a frozen stage-1 imitator."""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from torch import nn

from .. import keys as K
from ..envs.force_seek import ForceSeek
from ..envs.tracking_env import HandObjectTrackingEnv, replay_command
from .actor import exported_actor_net
from .compose import ComposeAction, restarted
from .networks import ResidualNet


BASE_KINDS = ("replay", "force", "imitator", "zero")


class _BankModule(nn.Module):
    """A base that reads the demo bank: its tensors are plain attributes (``TENSORS``), neither in the state
    dict nor in the weights a collector syncs, and move with the module (``.to(device)``)."""

    TENSORS: tuple[str, ...] = ()

    def _apply(self, fn, *args, **kwargs):
        for name in self.TENSORS:
            setattr(self, name, fn(getattr(self, name)))
        return super()._apply(fn, *args, **kwargs)


class ReplayBase(_BankModule):
    """PD replay of the retargeted reference (fingers = the command reference of the next frame, wrist 0),
    computed from the ``demo_index`` and ``frame`` keys alone, so it runs in any process. The command
    reference is the posture plus the commanded depth (``dataset.retarget.depth_gain``; 0: the posture)."""

    TENSORS = ("q", "length", "lower", "upper")

    def __init__(self, env: HandObjectTrackingEnv):
        super().__init__()
        b = env.bank
        self.q, self.length = b.q_cmd, b.length
        self.lower, self.upper = env.q_lower, env.q_upper

    def forward(self, demo_index: torch.Tensor, frame: torch.Tensor) -> torch.Tensor:
        nxt = torch.minimum(frame + 1, self.length[demo_index] - 1)
        return replay_command(self.q[demo_index, nxt], self.lower, self.upper)


class ForceBase(_BankModule):
    """PD replay whose fingers seek the human's force (``base=force``). The reference posture stops at the
    object's surface, so a position servo replaying it squeezes with almost nothing; here each finger's
    flexion joints get an offset that integrates the force error while the human presses with that finger,
    bounded, capped at the real hand's per-finger force ceiling and released with the human's release
    (:class:`tactiskill.envs.force_seek.ForceSeek`, the law the grasp search rolls out too). F_human is the
    reference of the next frame. A negative ``min_offset`` lets the loop open a finger whose reference posture
    alone presses harder than the human (pads a little inside the surface). The offset restarts at every reset
    (``is_init``); it is collection state, one row per world."""

    TENSORS = ("q", "f_human", "joint_finger", "flex_mask", "ceiling")

    def __init__(self, env: HandObjectTrackingEnv, gain: float, ceiling: float, thumb_ceiling: float, tau: float,
                 max_offset: float, release: float, min_offset: float = 0.0):
        super().__init__()
        self.law = ForceSeek(gain, ceiling, thumb_ceiling, tau, max_offset, release, min_offset)
        self.replay = ReplayBase(env)
        b = env.bank
        self.q = b.q  # the posture, not the command reference: the loop supplies the force
        self.f_human, self.h = b.f_human, env.num_hands
        self.joint_finger, self.flex_mask = env.joint_finger, env.flex_mask
        self.ceiling = self.law.ceilings(b.q.device)
        self.offset: torch.Tensor | None = None

    def forward(self, demo_index: torch.Tensor, frame: torch.Tensor, f_sim: torch.Tensor,
                is_init: torch.Tensor) -> torch.Tensor:
        n = demo_index.shape[0]
        nxt = torch.minimum(frame + 1, self.replay.length[demo_index] - 1)
        f = f_sim.reshape(n, self.h, 5)
        o = restarted(self.offset, f, is_init.reshape(n, 1, 1))
        self.offset = self.law.offset(o, self.f_human[demo_index, nxt], f, self.ceiling)
        return self.law.command(self.q[demo_index, nxt], self.replay.q[demo_index, nxt], self.offset, self.joint_finger,
                                self.flex_mask, self.replay.lower, self.replay.upper)


class ZeroBase(nn.Module):
    """Stage 1: no base; the residual is the whole command (mid-range fingers, reference wrist)."""

    def __init__(self, action_dim: int):
        super().__init__()
        self.action_dim = action_dim

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return observation.new_zeros(*observation.shape[:-1], self.action_dim)


class ImitatorBase(nn.Module):
    """A frozen stage-1 policy as the base: its deterministic command, compose(0, mu(obs, 0))."""

    def __init__(self, net: ResidualNet, compose: ComposeAction):
        super().__init__()
        self.net, self.compose = net.eval().requires_grad_(False), compose

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        zero = observation.new_zeros(*observation.shape[:-1], 18 * self.compose.h)
        return self.compose(zero, self.net(observation, zero))


def make_base(kind: str, env: HandObjectTrackingEnv, imitator: dict | None = None, params: dict | None = None
              ) -> TensorDictModule:
    """The frozen base as a TensorDict module writing ``base_action``; ``imitator`` is a stage-1 export,
    ``params`` the force base's settings (``conf/base/force.yaml``)."""
    h = env.num_hands
    if kind == "replay":
        return TensorDictModule(ReplayBase(env), in_keys=[K.DEMO_INDEX, K.FRAME], out_keys=[K.BASE_ACTION])
    if kind == "force":
        return TensorDictModule(ForceBase(env, **(params or {})), in_keys=[K.DEMO_INDEX, K.FRAME, K.F_SIM, K.IS_INIT],
                                out_keys=[K.BASE_ACTION])
    if kind == "zero":
        return TensorDictModule(ZeroBase(18 * h), in_keys=[K.OBSERVATION], out_keys=[K.BASE_ACTION])
    if kind == "imitator":
        if imitator is None:
            raise ValueError("base=imitator needs base.checkpoint (a stage-1 run directory or its policy.pt)")
        if imitator["num_hands"] != h:
            raise ValueError(f"base.checkpoint: the imitator drives {imitator['num_hands']} hand(s), the robot has {h}")
        net, compose = exported_actor_net(imitator)
        return TensorDictModule(ImitatorBase(net, compose), in_keys=[K.OBSERVATION], out_keys=[K.BASE_ACTION])
    raise KeyError(f"base: unknown kind {kind!r}; choose one of {BASE_KINDS}")

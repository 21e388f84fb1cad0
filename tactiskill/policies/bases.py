"""Frozen bases the residual corrects: PD replay of the retargeted reference, a zero command (stage 1),
or a frozen stage-1 imitator."""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from torch import nn

from .. import keys as K
from ..envs.tracking_env import HandObjectTrackingEnv, replay_command
from .actor import exported_actor_net
from .compose import ComposeAction
from .networks import ResidualNet


BASE_KINDS = ("replay", "imitator", "zero")


class ReplayBase(nn.Module):
    """PD replay of the retargeted reference (fingers = reference joints of the next frame, wrist 0),
    computed from the ``demo_index`` and ``frame`` keys alone, so it runs in any process."""

    def __init__(self, env: HandObjectTrackingEnv):
        super().__init__()
        b = env.bank
        self.q, self.length = b.q, b.length  # plain attributes: not in the state dict
        self.lower, self.upper = env.q_lower, env.q_upper

    def forward(self, demo_index: torch.Tensor, frame: torch.Tensor) -> torch.Tensor:
        nxt = torch.minimum(frame + 1, self.length[demo_index] - 1)
        return replay_command(self.q[demo_index, nxt], self.lower, self.upper)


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


def make_base(kind: str, env: HandObjectTrackingEnv, imitator: dict | None = None) -> TensorDictModule:
    """The frozen base as a TensorDict module writing ``base_action``; ``imitator`` is a stage-1 export."""
    h = env.num_hands
    if kind == "replay":
        return TensorDictModule(ReplayBase(env), in_keys=[K.DEMO_INDEX, K.FRAME], out_keys=[K.BASE_ACTION])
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

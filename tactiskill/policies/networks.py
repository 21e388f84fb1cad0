"""The networks: MLPs with ELU (widths ``algo.actor_cells``, ``algo.critic_cells``; the paper's [512, 256, 128]
under ``algo=ppo_paper``), the residual actor's mean network on the normalised observation and the base
action, and the critic on the normalised critic observation."""

from __future__ import annotations

import torch
from torch import nn
from torchrl.modules import MLP, ValueOperator

from .. import keys as K
from .normalizer import RunningNorm


def mlp(in_dim: int, out_dim: int, cells, init_gain: float | None = None) -> nn.Module:
    net = MLP(in_features=in_dim, out_features=out_dim, num_cells=list(cells), activation_class=nn.ELU)
    for m in net.modules():
        if isinstance(m, nn.Linear):
            nn.init.orthogonal_(m.weight, gain=2 ** 0.5)
            nn.init.zeros_(m.bias)
    last = [m for m in net.modules() if isinstance(m, nn.Linear)][-1]
    if init_gain is not None:
        nn.init.orthogonal_(last.weight, gain=init_gain)
    return net


class ResidualNet(nn.Module):
    def __init__(self, obs_dim: int, base_dim: int, out_dim: int, cells, init_gain: float):
        super().__init__()
        self.norm = RunningNorm(obs_dim)
        self.net = mlp(obs_dim + base_dim, out_dim, cells, init_gain)

    def forward(self, observation: torch.Tensor, base_action: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([self.norm(observation), base_action], -1))


class CriticNet(nn.Module):
    """Value network on the normalised critic observation, predicting a normalised value:
    V = mean + std * net(x) with (mean, std) moving statistics of the value targets (the kinematic
    baseline's ``normalize_value``). :meth:`update_value_stats` moves them PopArt-style (van Hasselt et
    al. 2016): the last layer is rescaled so every prediction is unchanged by the update."""

    def __init__(self, obs_dim: int, cells, value_decay: float = 0.1):
        super().__init__()
        self.norm = RunningNorm(obs_dim)
        self.net = mlp(obs_dim, 1, cells, init_gain=1.0)
        self.register_buffer("value_mean", torch.zeros(()))
        self.register_buffer("value_sq", torch.ones(()))
        self.register_buffer("value_updates", torch.zeros((), dtype=torch.long))
        self.decay = float(value_decay)

    @property
    def value_std(self) -> torch.Tensor:
        return (self.value_sq - self.value_mean ** 2).clamp(min=1e-4).sqrt()

    @torch.no_grad()
    def update_value_stats(self, targets: torch.Tensor) -> None:
        """Move (mean, std) toward the batch's value targets (the first batch sets them)."""
        t = targets.detach().reshape(-1).to(self.value_mean.dtype)
        if not torch.all(torch.isfinite(t)):
            raise FloatingPointError("CriticNet.update_value_stats: non-finite value target in the batch")
        beta = 1.0 if int(self.value_updates) == 0 else self.decay
        old_mean, old_std = self.value_mean.clone(), self.value_std
        self.value_mean.lerp_(t.mean(), beta)
        self.value_sq.lerp_(t.pow(2).mean(), beta)
        self.value_updates += 1
        new_std = self.value_std
        last = [m for m in self.net.modules() if isinstance(m, nn.Linear)][-1]
        last.weight.mul_(old_std / new_std)
        last.bias.copy_((old_std * last.bias + old_mean - self.value_mean) / new_std)

    def forward(self, critic_observation: torch.Tensor) -> torch.Tensor:
        return self.value_mean + self.value_std * self.net(self.norm(critic_observation))


def make_critic(critic_dim: int, cells) -> ValueOperator:
    return ValueOperator(CriticNet(critic_dim, cells), in_keys=[K.CRITIC_OBSERVATION], out_keys=[K.STATE_VALUE])


def normalizers(*modules: nn.Module) -> list[RunningNorm]:
    return [m for mod in modules for m in mod.modules() if isinstance(m, RunningNorm)]

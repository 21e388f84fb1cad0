"""One PPO update's parts, built once from the config: the critic, loss, GAE, optimiser and the penalties on
the policy mean. The train loop and the throughput benchmark share it."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from omegaconf import DictConfig
from torchrl.modules import ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from .. import keys as K
from .penalties import BoundsLoss, ResidualPrior
from ..policies.compose import ComposeAction
from ..policies.networks import make_critic
from .ppo import make_loss, make_optimizer, update


@dataclass
class Learner:
    """What one PPO update needs, built once from the config (:func:`make_learner`): the critic, loss,
    GAE, optimiser and the penalties on the policy mean. The train loop and the throughput benchmark
    share it."""

    critic: ValueOperator
    loss: ClipPPOLoss
    gae: GAE
    optim: torch.optim.Optimizer
    bounds: BoundsLoss
    prior: ResidualPrior
    algo: DictConfig

    def update(self, batch, generator: torch.Generator) -> dict[str, float]:
        return update(batch, self.loss, self.gae, self.optim, self.algo, generator, self.critic.module, self.bounds,
                      self.prior)


def make_learner(cfg: DictConfig, env, actor, compose: ComposeAction) -> Learner:
    algo, be = cfg.algo, env.base_env
    critic = make_critic(env.observation_spec[K.CRITIC_OBSERVATION].shape[-1], algo.critic_cells).to(cfg.device)
    loss, gae = make_loss(actor, critic, algo)
    bounds = BoundsLoss(compose, float(algo.bounds_loss_coef))
    prior = ResidualPrior(be.joint_finger, be.num_hands, bool(algo.residual.wrist), str(algo.residual_l2_gate),
                          float(cfg.reward.tau), float(algo.residual_l2_coef)).to(cfg.device)
    return Learner(critic, loss, gae, make_optimizer(loss, algo), bounds, prior, algo)

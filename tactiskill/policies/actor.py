"""The residual actor: its normal distribution (contact-gated log-probabilities), building it, and
rebuilding it from an export."""

from __future__ import annotations

import torch
import torch.distributions as D
from tensordict.nn import TensorDictModule, TensorDictSequential
from tensordict.nn.distributions import AddStateIndependentNormalScale
from torchrl.modules import IndependentNormal, ProbabilisticActor

from .. import keys as K
from .compose import ComposeAction, residual_dim
from .networks import ResidualNet


def actor_from_export(export: dict) -> ProbabilisticActor:
    """Rebuild an exported actor (network, normaliser statistics and residual std)."""
    r, h = export["residual"], int(export["num_hands"])
    actor = make_actor(int(export["obs_dim"]), h, export["cells"], r["wrist"], r["log_std_init"], r["init_gain"],
                       gated=is_gated(r, str(export["stage"])))
    actor.load_state_dict(export["actor"])
    return actor


def residual_net(actor: ProbabilisticActor) -> ResidualNet:
    return actor.module[0][0].module  # ProbabilisticActor -> head -> TensorDictModule(ResidualNet)


def exported_actor_net(export: dict) -> tuple[ResidualNet, ComposeAction]:
    """The residual network (with its normaliser) and the action composition of an export."""
    r, h = export["residual"], int(export["num_hands"])
    return residual_net(actor_from_export(export)), ComposeAction(h, r["finger_scale"], r["wrist_scale"], r["wrist"])


class ResidualNormal(D.Independent):
    """The residual's diagonal normal whose log-probability and entropy count only the dims the contact gate
    lets through (``gate > 0``, :class:`~tactiskill.policies.compose.ContactGate`): a gated-off dim's sample
    never reaches the env, so leaving it in PPO's likelihood ratio would add noise that no return can explain
    (and clip updates for it). Without a gate in its input (an exported actor run on observations alone) it
    is the plain normal. The mean is the plain normal's."""

    def __init__(self, loc: torch.Tensor, scale: torch.Tensor, gate: torch.Tensor | None = None):
        super().__init__(D.Normal(loc, scale), 1)
        self.mask = None if gate is None else (gate > 0).to(loc.dtype)  # None: no gate in the input, every dim

    def log_prob(self, value: torch.Tensor) -> torch.Tensor:
        lp = self.base_dist.log_prob(value)
        return (lp if self.mask is None else lp * self.mask).sum(-1)

    def entropy(self) -> torch.Tensor:
        e = self.base_dist.entropy()
        return (e if self.mask is None else e * self.mask).sum(-1)

    @property
    def deterministic_sample(self) -> torch.Tensor:
        return self.base_dist.loc


def make_actor(obs_dim: int, num_hands: int, cells, wrist: bool, log_std_init: float, init_gain: float,
               gated: bool = False) -> ProbabilisticActor:
    """The residual actor; ``gated``: its distribution counts only the contact gate's dims
    (``residual_gate``, written before the actor runs, see :func:`~tactiskill.policies.factory.make_policy`)."""
    r = residual_dim(num_hands, wrist)
    net = ResidualNet(obs_dim, 18 * num_hands, r, cells, init_gain)
    head = TensorDictSequential(
        TensorDictModule(net, in_keys=[K.OBSERVATION, K.BASE_ACTION], out_keys=["loc_raw"]),
        TensorDictModule(AddStateIndependentNormalScale(r, init_value=log_std_init), in_keys=["loc_raw"],
                         out_keys=["loc", "scale"]))
    if not gated:
        return ProbabilisticActor(head, in_keys=["loc", "scale"], out_keys=[K.RESIDUAL],
                                  distribution_class=IndependentNormal, return_log_prob=True)
    return ProbabilisticActor(head, in_keys={"loc": "loc", "scale": "scale", "gate": K.RESIDUAL_GATE},
                              out_keys=[K.RESIDUAL], distribution_class=ResidualNormal, return_log_prob=True)


def is_gated(residual: dict, stage: str) -> bool:
    """Whether a run's actor is gated (``algo.residual`` of its config or export; stage 1 never is)."""
    return stage != "imitator" and str(residual["gate"]) == "contact"

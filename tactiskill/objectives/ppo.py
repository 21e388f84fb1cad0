"""PPO pieces: the clipped loss, GAE, the optimiser, a learning-rate schedule and one update.

Defaults follow the paper's table (lr 3e-4, gamma 0.99, lambda 0.95, 5 epochs) and the kinematic
baseline's PPO (clip 0.2, clipped value loss, no entropy bonus, gradient norm 1.0, KL-adaptive lr with
target 0.008). Rewards are multiplied by ``reward_scale`` before GAE and the critic predicts normalised
values; actor and critic gradients are clipped separately so the critic's never throttle the actor.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from .. import keys as K

SCHEDULES = ("adaptive", "linear", "constant")
KL_ESTIMATORS = ("sample", "analytic")  # algo.kl_estimator: which KL drives the adaptive schedule


def kl_key(algo) -> str:
    """The update statistic the adaptive schedule reads (``algo.kl_estimator``): ``sample`` is TorchRL's
    ``kl_approx``, mean(log pi_old(a) - log pi_new(a)) over the batch's actions; ``analytic`` is the exact
    KL(pi_new || pi_old) of the diagonal normals at the batch's states (the kinematic baseline's rl_games
    ``policy_kl``)."""
    kind = str(algo.kl_estimator)
    if kind not in KL_ESTIMATORS:
        raise KeyError(f"algo.kl_estimator: unknown {kind!r}; choose one of {KL_ESTIMATORS}")
    return "kl_approx" if kind == "sample" else "kl"


def gaussian_kl(dist, old_loc: torch.Tensor, old_scale: torch.Tensor) -> torch.Tensor:
    """Batch mean of KL(dist || N(old_loc, old_scale)) summed over dims; a gated
    :class:`~tactiskill.policies.actor.ResidualNormal` counts only its gate's dims."""
    new = dist.base_dist
    kl = torch.distributions.kl_divergence(torch.distributions.Normal(new.loc, new.scale),
                                           torch.distributions.Normal(old_loc, old_scale))
    mask = getattr(dist, "mask", None)
    return (kl if mask is None else kl * mask).sum(-1).mean()


class _ClipPPOLoss(ClipPPOLoss):
    """ClipPPOLoss that keeps the current policy distribution of its last call (``last_dist``), so
    penalties on the policy mean (the bounds loss) reuse its forward pass instead of running the actor
    a second time per minibatch."""

    last_dist = None

    def _log_weight(self, tensordict, adv_shape):
        out = super()._log_weight(tensordict, adv_shape)
        self.last_dist = out[1]
        return out


def make_loss(actor, critic, algo) -> tuple[ClipPPOLoss, GAE]:
    loss = _ClipPPOLoss(actor, critic, clip_epsilon=float(algo.clip_epsilon), entropy_bonus=float(algo.entropy_coef) > 0,
                       entropy_coeff=float(algo.entropy_coef) or None, critic_coeff=float(algo.critic_coef),
                       loss_critic_type="l2", normalize_advantage=True,
                       clip_value=float(algo.clip_epsilon) if algo.clip_value else None)
    gae = GAE(gamma=float(algo.gamma), lmbda=float(algo.lmbda), value_network=critic, average_gae=False)
    return loss, gae


def make_optimizer(loss: ClipPPOLoss, algo) -> torch.optim.Adam:
    """Adam over the actor (param group 0, the scheduled lr) and the critic (group 1: ``algo.critic_lr``,
    held constant, so the KL-adaptive actor schedule cannot starve the value fit; null: the actor's)."""
    actor = list(loss.actor_network_params.flatten_keys().values(True, True))
    critic = list(loss.critic_network_params.flatten_keys().values(True, True))
    critic_lr = algo.critic_lr
    # foreach: one multi-tensor kernel per Adam op instead of one per parameter (bit-identical to the
    # per-tensor loop over the quickstart's updates on CPU; fused=True is not)
    return torch.optim.Adam([{"params": actor, "lr": float(algo.lr), "scheduled": True},
                             {"params": critic, "lr": float(algo.lr if critic_lr is None else critic_lr),
                              "scheduled": critic_lr is None}], foreach=True)


class LRSchedule:
    """``adaptive``: lr /= 1.5 when KL > 2 * target, *= 1.5 when KL < target / 2 (clamped to
    [1e-6, 1e-2]); ``linear``: lr0 -> 0 over the run; ``constant``. Applies to the optimiser's param
    groups marked ``scheduled`` (all groups when none is marked), looked up at each step: the optimiser's
    ``load_state_dict`` (a resumed run) replaces its group dicts, so groups kept from before would be
    stale and the schedule would no longer reach the optimiser."""

    def __init__(self, optim: torch.optim.Optimizer, kind: str, lr: float, kl_target: float = 0.008):
        if kind not in SCHEDULES:
            raise KeyError(f"algo.lr_schedule: unknown {kind!r}; choose one of {SCHEDULES}")
        self.optim, self.kind, self.lr0, self.kl_target = optim, kind, float(lr), float(kl_target)
        self.lr = float(lr)

    @property
    def groups(self) -> list[dict]:
        groups = self.optim.param_groups
        return [g for g in groups if g.get("scheduled", True)] or groups

    def step(self, kl: float, progress: float) -> float:
        if self.kind == "adaptive" and math.isfinite(kl):
            if kl > 2.0 * self.kl_target:
                self.lr = max(self.lr / 1.5, 1e-6)
            elif kl < 0.5 * self.kl_target:
                self.lr = min(self.lr * 1.5, 1e-2)
        elif self.kind == "linear":
            self.lr = self.lr0 * max(1.0 - progress, 0.0)
        for g in self.groups:
            g["lr"] = self.lr
        return self.lr

    def state_dict(self) -> dict:
        return {"lr": self.lr}

    def load_state_dict(self, state: dict) -> None:
        self.lr = float(state["lr"])
        for g in self.groups:
            g["lr"] = self.lr


def minibatch_keys(loss: ClipPPOLoss, batch: TensorDictBase) -> list:
    """The batch entries one :func:`minibatch_loss` reads: the loss's inputs at time t (the actor's,
    gate included; with the advantage precomputed none of ``next``), the advantage, value
    target and old value, the collecting policy's ``loc``/``scale`` (for the KL) and the prior's
    ``tactile_target``. Indexing only these makes each minibatch gather ~8 tensors instead of ~90."""
    tk = loss.tensor_keys
    want = [k for k in loss.in_keys if not (isinstance(k, tuple) and k[0] == "next")]
    want += [tk.advantage, tk.value_target, tk.value, "loc", "scale", K.TACTILE_TARGET]
    present = set(batch.keys(True, True))
    return list(dict.fromkeys(k for k in want if k in present))


def minibatch_loss(td: TensorDictBase, loss: ClipPPOLoss, bounds=None, prior=None) -> tuple[torch.Tensor, dict]:
    """The total loss of one minibatch and its parts: the clipped objective, the critic's loss, coef x
    each penalty on the policy mean (taken from the loss's own forward pass), and the exact KL to the
    collecting policy (``kl``, detached)."""
    old_loc, old_scale = td.get("loc"), td.get("scale")  # the collecting policy's, read before the loss runs
    out = loss(td)
    total = out["loss_objective"] + out["loss_critic"] + out.get("loss_entropy", 0.0)
    mu = loss.last_dist.mean
    if bounds is not None:
        out["loss_bounds"], out["mean_out_of_box"] = bounds(td.get(K.BASE_ACTION), mu, td.get(K.RESIDUAL_GATE, None))
        total = total + bounds.coef * out["loss_bounds"]
    if prior is not None:
        out["loss_residual_l2"] = prior(td, mu)
        total = total + prior.coef * out["loss_residual_l2"]
    out["kl"] = gaussian_kl(loss.last_dist, old_loc, old_scale).detach()
    return total, out


def update(batch: TensorDictBase, loss: ClipPPOLoss, gae: GAE, optim: torch.optim.Optimizer, algo,
           generator: torch.Generator, critic=None, bounds=None, prior=None) -> dict[str, float]:
    """GAE on the [N, T] batch, then ``algo.epochs`` passes of shuffled minibatches.

    ``critic`` (a :class:`~tactiskill.policies.networks.CriticNet`) has its value statistics moved to
    this batch's targets, and the value clip becomes ``clip_epsilon`` x the value std (the clip acts on
    the normalised value, as in the kinematic baseline, not on raw returns of O(10-100)). ``bounds`` (a
    :class:`~tactiskill.objectives.penalties.BoundsLoss`) and ``prior`` (a
    :class:`~tactiskill.objectives.penalties.ResidualPrior`, used when its coef > 0) add their coef x their
    penalty on the policy mean, taken from the loss's own forward pass."""
    batch = batch.clone(False)
    batch.set(("next", K.REWARD), batch.get(("next", K.REWARD)) * float(algo.reward_scale))
    with torch.no_grad():
        gae(batch)
    if critic is not None:
        critic.update_value_stats(batch.get("value_target"))
        if algo.clip_value:
            loss.clip_value.fill_(float(algo.clip_epsilon) * float(critic.value_std))
    flat = batch.select(*minibatch_keys(loss, batch)).reshape(-1)
    n, k = flat.shape[0], int(algo.minibatches)
    if not 1 <= k <= n:
        raise ValueError(f"algo.minibatches={k} must be in [1, {n}] (the batch's frames, env.num_envs x algo.horizon)")
    mb = n // k
    actor_params = list(loss.actor_network_params.flatten_keys().values(True, True))
    critic_params = list(loss.critic_network_params.flatten_keys().values(True, True))
    sums: dict[str, float] = {}
    count = 0
    prior = prior if prior is not None and prior.coef > 0 else None
    for _ in range(int(algo.epochs)):
        perm = torch.randperm(n, generator=generator)
        for i in range(0, n - mb + 1, mb):
            total, out = minibatch_loss(flat[perm[i: i + mb]], loss, bounds, prior)
            optim.zero_grad(set_to_none=True)
            total.backward()
            gn_a = torch.nn.utils.clip_grad_norm_(actor_params, float(algo.max_grad_norm), foreach=True)
            gn_c = torch.nn.utils.clip_grad_norm_(critic_params, float(algo.max_grad_norm), foreach=True)
            optim.step()
            vals = {"loss_objective": out["loss_objective"], "loss_critic": out["loss_critic"],
                    "kl_approx": out.get("kl_approx", torch.tensor(float("nan"))),
                    "clip_fraction": out.get("clip_fraction", torch.tensor(float("nan"))),
                    "kl": out["kl"], "grad_norm_actor": gn_a, "grad_norm_critic": gn_c}
            vals.update({k: out[k] for k in ("loss_bounds", "mean_out_of_box", "loss_residual_l2") if k in out.keys()})
            for k, v in vals.items():
                sums[k] = sums.get(k, 0.0) + float(v.detach() if torch.is_tensor(v) else v)
            count += 1
    stats = {k: v / max(count, 1) for k, v in sums.items()}
    stats["advantage_std"] = float(batch.get("advantage").std())
    stats["value_target_mean"] = float(batch.get("value_target").mean())
    if critic is not None:
        stats["value_std"] = float(critic.value_std)
    return stats

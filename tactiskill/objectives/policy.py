"""Policies: a frozen base command plus a learned, scaled residual (paper §4.2, ManipTrans §2b-2c).

    base_action  = base(td)                                  # replay | imitator | zero (stage 1)
    residual     ~ N(mu(norm(observation) ++ base_action), sigma)   # state-independent sigma
    action       = [clip(base_fingers + s_f * residual_fingers, -1, 1),
                    base_wrist + s_w * residual_wrist]        # wrist part only with residual.wrist
    (+ grip_g * s_g * F_human_i on finger i's flexion joints)  # residual.grip_scale > 0: one grip unit per hand

The actor reads only ``observation`` (never a privileged key) and the base action; the critic reads
``critic_observation``. Both are MLPs [512, 256, 128] with ELU (paper appendix). The residual head
starts near zero (last layer gain ``init_gain``) so the composite policy starts as its base.
"""

from __future__ import annotations

import torch
import torch.distributions as D
from tensordict.nn import TensorDictModule, TensorDictSequential
from tensordict.nn.distributions import AddStateIndependentNormalScale
from torch import nn
from torchrl.modules import MLP, IndependentNormal, ProbabilisticActor, ValueOperator

from .. import keys as K
from ..envs.tracking_env import HandObjectTrackingEnv, replay_command
from .normalizer import RunningNorm

BASE_KINDS = ("replay", "imitator", "zero")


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


class ReplayBase(nn.Module):
    """PD replay of the retargeted reference (fingers = reference joints of the next frame, wrist 0),
    computed from the ``demo_index`` and ``frame`` keys alone, so it runs in any process."""

    def __init__(self, env: HandObjectTrackingEnv, grip: float = 0.0):
        super().__init__()
        b = env.bank
        self.q, self.f, self.length = b.q, b.f_human, b.length  # plain attributes: not in the state dict
        self.lower, self.upper, self.grip = env.q_lower, env.q_upper, float(grip)
        self.joint_finger, self.flex_mask = env.joint_finger, env.flex_mask

    def forward(self, demo_index: torch.Tensor, frame: torch.Tensor) -> torch.Tensor:
        nxt = torch.minimum(frame + 1, self.length[demo_index] - 1)
        return replay_command(self.q[demo_index, nxt], self.f[demo_index, nxt], self.lower, self.upper, self.grip,
                              self.joint_finger, self.flex_mask)


class ZeroBase(nn.Module):
    """Stage 1: no base; the residual is the whole command (mid-range fingers, reference wrist)."""

    def __init__(self, action_dim: int):
        super().__init__()
        self.action_dim = action_dim

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return observation.new_zeros(*observation.shape[:-1], self.action_dim)


class ResidualNet(nn.Module):
    def __init__(self, obs_dim: int, base_dim: int, out_dim: int, cells, init_gain: float):
        super().__init__()
        self.norm = RunningNorm(obs_dim)
        self.net = mlp(obs_dim + base_dim, out_dim, cells, init_gain)

    def forward(self, observation: torch.Tensor, base_action: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([self.norm(observation), base_action], -1))


class GripSynergy(nn.Module):
    """The grip synergy (``algo.residual.grip_scale``, rad per N per unit): one residual unit ``g`` per hand
    flexes every finger's flexion joints by ``scale * g * F_human_i`` (finger i's human force now), so a
    single unit squeezes the whole grasp in the human's force pattern. g = 0 leaves the command as is; it
    does nothing where the human does not press."""

    def __init__(self, joint_finger, flex_mask, q_lower, q_upper, num_hands: int, scale: float):
        super().__init__()
        if not float(scale) > 0.0:
            raise ValueError(f"algo.residual.grip_scale must be > 0 (rad/N per unit) to add a grip synergy, got {scale}")
        self.h, self.scale = int(num_hands), float(scale)
        self.register_buffer("joint_finger", torch.as_tensor(joint_finger, dtype=torch.long))
        # action units per rad on each finger joint (the command maps [-1, 1] onto [lower, upper])
        per_rad = 2.0 / (torch.as_tensor(q_upper) - torch.as_tensor(q_lower))
        self.register_buffer("per_newton", torch.as_tensor(flex_mask, dtype=torch.float32) * per_rad)

    def forward(self, g: torch.Tensor, tactile_target: torch.Tensor) -> torch.Tensor:
        """g [..., H], tactile_target [..., 5 H] (N) -> finger command offsets [..., H, 12]."""
        f = tactile_target.reshape(*g.shape[:-1], self.h, 5)[..., self.joint_finger]
        return self.scale * g[..., None] * f * self.per_newton


class ComposeAction(nn.Module):
    """action = base (+) scaled residual; residual dims are 12 (fingers) or 18 (+ wrist) per hand, then
    one grip unit per hand when ``grip`` (a :class:`GripSynergy`) is given.

    An optional per-dim ``weight`` (``[..., residual dims]``, see :class:`ContactGate`) multiplies the
    residual before it is added. The env-facing ``forward`` reads :attr:`in_keys`: base action, residual,
    then the gate weight if ``gated`` and the tactile target (F_human) if ``grip``."""

    def __init__(self, num_hands: int, finger_scale: float, wrist_scale: float, wrist: bool,
                 grip: GripSynergy | None = None, gated: bool = False):
        super().__init__()
        self.h, self.fs, self.ws, self.wrist = num_hands, float(finger_scale), float(wrist_scale), bool(wrist)
        self.grip, self.gated = grip, bool(gated)

    @property
    def dim(self) -> int:
        """Residual dims: 12 or 18 per hand (+ 1 per hand with the grip synergy)."""
        return residual_dim(self.h, self.wrist, self.grip is not None)

    @property
    def in_keys(self) -> list[str]:
        return [K.BASE_ACTION, K.RESIDUAL] + ([K.RESIDUAL_GATE] if self.gated else []) + \
            ([K.TACTILE_TARGET] if self.grip is not None else [])

    def forward(self, base_action: torch.Tensor, residual: torch.Tensor, *extra: torch.Tensor) -> torch.Tensor:
        weight = extra[0] if self.gated else None
        f = extra[-1] if self.grip is not None else None
        return self.unclamped(base_action, residual, weight, f).clamp(-1.0, 1.0)

    def unclamped(self, base_action: torch.Tensor, residual: torch.Tensor, weight: torch.Tensor | None = None,
                  tactile_target: torch.Tensor | None = None) -> torch.Tensor:
        """base (+) scaled (and gated) residual before the clamp to the action box [-1, 1]."""
        lead = base_action.shape[:-1]
        if weight is not None:
            residual = residual * weight
        n = self.h * (18 if self.wrist else 12)
        base = base_action.reshape(*lead, self.h, 18)
        res = residual[..., :n].reshape(*lead, self.h, 18 if self.wrist else 12)
        fingers = base[..., :12] + self.fs * res[..., :12]
        if self.grip is not None:
            if tactile_target is None:
                raise ValueError("ComposeAction: the grip synergy needs the tactile target (F_human)")
            fingers = fingers + self.grip(residual[..., n:], tactile_target)
        wrist = base[..., 12:] + self.ws * res[..., 12:] if self.wrist else base[..., 12:]
        return torch.cat([fingers, wrist], -1).reshape(*lead, self.h * 18)


GATES = ("none", "contact")  # algo.residual.gate


def finger_weights_to_dims(w: torch.Tensor, joint_finger: torch.Tensor, wrist: bool, grip: float | None = None
                           ) -> torch.Tensor:
    """Per-finger weights ``[..., H, 5]`` as per-residual-dim weights ``[..., H * (12 | 18) (+ H)]``: each
    joint takes its finger's weight, wrist dims 1, and with ``grip`` (not None) each hand's grip unit
    that value."""
    h = w.shape[-2]
    w = w[..., joint_finger]  # [..., H, 12]
    if wrist:
        w = torch.cat([w, w.new_ones(*w.shape[:-1], 6)], -1)
    w = w.flatten(-2)
    if grip is not None:
        w = torch.cat([w, w.new_full((*w.shape[:-1], h), float(grip))], -1)
    return w


class ContactGate(nn.Module):
    """Per-dim weight of the residual from the demonstration's contact signals (``algo.residual.gate``):
    a finger's joints get weight 1 while the human presses with it (F_human > ``tau``) or its human
    fingertip is within ``distance`` of the object, ``floor`` otherwise; wrist dims always 1. With floor
    0 the fingers the human does not use follow the base exactly, and the residual acts where the
    demonstration has contact. Both signals come from the demonstration (the human force reference the
    actor observes and the human fingertip-object distance), not from simulator state."""

    def __init__(self, joint_finger: torch.Tensor, num_hands: int, wrist: bool, tau: float, distance: float,
                 floor: float, grip: bool = False):
        super().__init__()
        if not 0.0 <= float(floor) <= 1.0:
            raise ValueError(f"algo.residual.gate_floor must be in [0, 1], got {floor}")
        if not float(distance) >= 0.0:
            raise ValueError(f"algo.residual.gate_distance must be >= 0 (m), got {distance}")
        self.register_buffer("joint_finger", torch.as_tensor(joint_finger, dtype=torch.long))
        self.h, self.wrist = int(num_hands), bool(wrist)
        self.tau, self.distance, self.floor = float(tau), float(distance), float(floor)
        self.grip = bool(grip)  # the grip units pass (they act only where the human presses)

    def forward(self, tactile_target: torch.Tensor, tip_distance: torch.Tensor) -> torch.Tensor:
        lead = tactile_target.shape[:-1]
        f = tactile_target.reshape(*lead, self.h, 5)
        d = tip_distance.reshape(*lead, self.h, 5)
        on = ((f > self.tau) | (d < self.distance)).to(f.dtype)
        return finger_weights_to_dims(self.floor + (1.0 - self.floor) * on, self.joint_finger, self.wrist,
                                      1.0 if self.grip else None)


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

    def forward(self, base_action: torch.Tensor, mu: torch.Tensor, weight: torch.Tensor | None = None,
                tactile_target: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """(loss, fraction of mean command dims outside the box) for the mean residual ``mu`` (gated by
        ``weight`` as the policy composed it, see :class:`ContactGate`; ``tactile_target`` for the grip
        synergy)."""
        excess = (self.compose.unclamped(base_action, mu, weight, tactile_target).abs() - 1.0).clamp(min=0.0)
        return excess.pow(2).sum(-1).mean(), (excess > 0).float().mean()


class ResidualPrior(nn.Module):
    """The residual prior sum_d w_d mu_d^2 (batch mean), weighted by ``coef`` (``algo.residual_l2_coef``;
    0: off) in the update: ``gate="all"`` weighs every residual dim 1; ``gate="free"`` only the joints of
    fingers the human is not pressing with (F_human < ``tau``), so free fingers follow the base while the
    contact fingers stay free to press (wrist dims always 1, grip units 0: they act only on pressing fingers)."""

    GATES = ("all", "free")

    def __init__(self, joint_finger: torch.Tensor, num_hands: int, wrist: bool, gate: str = "all", tau: float = 0.3,
                 coef: float = 0.0, grip: bool = False):
        super().__init__()
        if gate not in self.GATES:
            raise KeyError(f"algo.residual_l2_gate: unknown {gate!r}; choose one of {self.GATES}")
        self.register_buffer("joint_finger", torch.as_tensor(joint_finger, dtype=torch.long))
        self.h, self.wrist, self.gate, self.tau = int(num_hands), bool(wrist), gate, float(tau)
        self.coef = _coef("residual_l2_coef", coef)
        self.grip = bool(grip)

    def forward(self, td, mu: torch.Tensor) -> torch.Tensor:
        sq = mu.pow(2)
        if self.gate == "all":
            return sq.sum(-1).mean()
        free = (td.get(K.TACTILE_TARGET).reshape(*mu.shape[:-1], self.h, 5) < self.tau).to(mu.dtype)
        w = finger_weights_to_dims(free, self.joint_finger, self.wrist, 0.0 if self.grip else None)
        return (w * sq).sum(-1).mean()


class ImitatorBase(nn.Module):
    """A frozen stage-1 policy as the base: its deterministic command, compose(0, mu(obs, 0))."""

    def __init__(self, net: ResidualNet, compose: ComposeAction):
        super().__init__()
        self.net, self.compose = net.eval().requires_grad_(False), compose

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        zero = observation.new_zeros(*observation.shape[:-1], 18 * self.compose.h)
        return self.compose(zero, self.net(observation, zero))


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


def residual_dim(num_hands: int, wrist: bool, grip: bool = False) -> int:
    return num_hands * ((18 if wrist else 12) + (1 if grip else 0))


def make_base(kind: str, env: HandObjectTrackingEnv, grip: float = 0.0, imitator: dict | None = None
              ) -> TensorDictModule:
    """The frozen base as a TensorDict module writing ``base_action``; ``imitator`` is a stage-1 export."""
    h = env.num_hands
    if kind == "replay":
        return TensorDictModule(ReplayBase(env, grip), in_keys=[K.DEMO_INDEX, K.FRAME], out_keys=[K.BASE_ACTION])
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


def actor_from_export(export: dict) -> ProbabilisticActor:
    """Rebuild an exported actor (network, normaliser statistics and residual std)."""
    r, h = export["residual"], int(export["num_hands"])
    stage = str(export.get("stage", "residual"))
    actor = make_actor(int(export["obs_dim"]), h, export["cells"], r["wrist"], r["log_std_init"], r["init_gain"],
                       gated=is_gated(r, stage), grip=has_grip(r, stage), noise=noise_rho(r) > 0.0)
    actor.load_state_dict(export["actor"])
    return actor


def residual_net(actor: ProbabilisticActor) -> ResidualNet:
    return actor.module[0][0].module  # ProbabilisticActor -> head -> TensorDictModule(ResidualNet)


def exported_actor_net(export: dict) -> tuple[ResidualNet, ComposeAction]:
    """The residual network (with its normaliser) and the action composition of an export."""
    r, h = export["residual"], int(export["num_hands"])
    if has_grip(r, str(export.get("stage", "residual"))):
        raise ValueError("a base export cannot carry a grip synergy (algo.residual.grip_scale); use a stage-1 imitator")
    return residual_net(actor_from_export(export)), ComposeAction(h, r["finger_scale"], r["wrist_scale"], r["wrist"])


class ResidualNormal(D.Independent):
    """The residual's diagonal normal. ``gate`` (:class:`ContactGate`): log-probability and entropy count
    only the dims the gate lets through (``gate > 0``); a gated-off dim's sample never reaches the env, so
    leaving it in PPO's likelihood ratio would add noise that no return can explain (and clip updates for
    it). ``noise`` (:class:`CorrelatedNoise`): a sample is ``loc + scale * noise`` instead of a fresh draw,
    so the exploration is correlated in time while each step's marginal (and its log-probability, which
    PPO's ratio uses) is this normal's, as in colored-noise PPO (Hollenstein et al., AAAI 2024). The mean
    is the plain normal's."""

    def __init__(self, loc: torch.Tensor, scale: torch.Tensor, gate: torch.Tensor | None = None,
                 noise: torch.Tensor | None = None):
        super().__init__(D.Normal(loc, scale), 1)
        self.mask = None if gate is None else (gate > 0).to(loc.dtype)
        self.noise = noise

    def rsample(self, sample_shape=()) -> torch.Tensor:
        if self.noise is None:
            return super().rsample(sample_shape)
        if tuple(sample_shape):
            raise ValueError("ResidualNormal: a noise-driven sample has no sample_shape")
        return self.base_dist.loc + self.base_dist.scale * self.noise

    def log_prob(self, value: torch.Tensor) -> torch.Tensor:
        lp = self.base_dist.log_prob(value)
        return (lp if self.mask is None else lp * self.mask).sum(-1)

    def entropy(self) -> torch.Tensor:
        e = self.base_dist.entropy()
        return (e if self.mask is None else e * self.mask).sum(-1)

    @property
    def deterministic_sample(self) -> torch.Tensor:
        return self.base_dist.loc


class CorrelatedNoise(nn.Module):
    """Temporally correlated exploration noise (``algo.residual.noise_rho`` = rho in (0, 1)): one AR(1)
    process per world and residual dim, eps_t = rho * eps_{t-1} + sqrt(1 - rho^2) * w_t with w_t ~ N(0, 1),
    so every step's marginal stays N(0, 1) while consecutive draws correlate by rho (about 1 / (1 - rho)
    steps of memory). Per-step white noise averages out within a few control steps at the PD joints; a
    correlated draw holds a squeeze or a push long enough to change what the object does. The state
    persists across episode resets (the marginal is the same at every step) and restarts when the batch
    shape changes; it is collection state, not part of any checkpoint."""

    def __init__(self, dim: int, rho: float):
        super().__init__()
        if not 0.0 < float(rho) < 1.0:
            raise ValueError(f"algo.residual.noise_rho must be in (0, 1) for correlated noise (0 turns it off), "
                             f"got {rho}")
        self.dim, self.rho = int(dim), float(rho)
        self.eps: torch.Tensor | None = None

    def forward(self, base_action: torch.Tensor) -> torch.Tensor:
        shape = (*base_action.shape[:-1], self.dim)
        w = torch.randn(shape, dtype=base_action.dtype, device=base_action.device)
        if self.eps is None or self.eps.shape != shape:
            self.eps = w  # stationary start
        else:
            self.eps = self.rho * self.eps + (1.0 - self.rho ** 2) ** 0.5 * w
        return self.eps


def make_actor(obs_dim: int, num_hands: int, cells, wrist: bool, log_std_init: float, init_gain: float,
               gated: bool = False, grip: bool = False, noise: bool = False) -> ProbabilisticActor:
    """The residual actor; ``gated``: its distribution counts only the contact gate's dims
    (``residual_gate``, written before the actor runs, see :func:`make_policy`); ``grip``: one more
    output per hand, the grip synergy's unit (:class:`GripSynergy`); ``noise``: its samples come from
    ``residual_noise`` (:class:`CorrelatedNoise`). All three use :class:`ResidualNormal`."""
    r = residual_dim(num_hands, wrist, grip)
    net = ResidualNet(obs_dim, 18 * num_hands, r, cells, init_gain)
    head = TensorDictSequential(
        TensorDictModule(net, in_keys=[K.OBSERVATION, K.BASE_ACTION], out_keys=["loc_raw"]),
        TensorDictModule(AddStateIndependentNormalScale(r, init_value=log_std_init), in_keys=["loc_raw"],
                         out_keys=["loc", "scale"]))
    if not (gated or noise):
        return ProbabilisticActor(head, in_keys=["loc", "scale"], out_keys=[K.RESIDUAL],
                                  distribution_class=IndependentNormal, return_log_prob=True)
    in_keys = {"loc": "loc", "scale": "scale"} | ({"gate": K.RESIDUAL_GATE} if gated else {}) | \
        ({"noise": K.RESIDUAL_NOISE} if noise else {})
    return ProbabilisticActor(head, in_keys=in_keys, out_keys=[K.RESIDUAL], distribution_class=ResidualNormal,
                              return_log_prob=True)


def has_grip(residual: dict, stage: str) -> bool:
    """Whether a run's residual has the grip synergy (``algo.residual.grip_scale`` > 0; stage 1 never)."""
    return stage != "imitator" and float(residual.get("grip_scale", 0.0) or 0.0) > 0.0


def noise_rho(residual: dict) -> float:
    """``algo.residual.noise_rho`` of a run's config or export: the exploration noise's step-to-step
    correlation (0, the default and older exports: independent draws; see :class:`CorrelatedNoise`)."""
    rho = float(residual.get("noise_rho", 0.0) or 0.0)
    if not 0.0 <= rho < 1.0:
        raise ValueError(f"algo.residual.noise_rho must be in [0, 1) (0: white noise), got {rho}")
    return rho


def is_gated(residual: dict, stage: str) -> bool:
    """Whether a run's actor is gated (``algo.residual`` of its config or export; stage 1 never is)."""
    return stage != "imitator" and str(residual.get("gate", "none")) == "contact"


def make_critic(critic_dim: int, cells) -> ValueOperator:
    return ValueOperator(CriticNet(critic_dim, cells), in_keys=[K.CRITIC_OBSERVATION], out_keys=[K.STATE_VALUE])


def make_policy(base: TensorDictModule, actor: ProbabilisticActor, compose: ComposeAction,
                gate: ContactGate | None = None, noise: CorrelatedNoise | None = None) -> TensorDictSequential:
    """The collector's policy: base -> (contact gate ->) (correlated noise ->) residual actor -> composed
    env action."""
    if compose.gated != (gate is not None):
        raise ValueError("make_policy: a contact gate needs a gated ComposeAction and vice versa")
    mods = [base] + ([TensorDictModule(gate, in_keys=[K.TACTILE_TARGET, K.TIP_DISTANCE], out_keys=[K.RESIDUAL_GATE])]
                     if gate is not None else [])
    if noise is not None:
        mods.append(TensorDictModule(noise, in_keys=[K.BASE_ACTION], out_keys=[K.RESIDUAL_NOISE]))
    return TensorDictSequential(*mods, actor, TensorDictModule(compose, in_keys=compose.in_keys, out_keys=[K.ACTION]))


def normalizers(*modules: nn.Module) -> list[RunningNorm]:
    return [m for mod in modules for m in mod.modules() if isinstance(m, RunningNorm)]

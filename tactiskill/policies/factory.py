"""Building the policy from a config: the frozen base, the residual actor, the action composition (contact
gate, residual low-pass) and the export a deployed or re-evaluated policy is rebuilt from."""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.modules import ProbabilisticActor

from .. import checkpoint as C
from .. import keys as K
from ..envs.force_seek import force_settings
from ..rewards.kernels import TACTILE_KERNELS
from .actor import is_gated, make_actor
from .bases import make_base
from .compose import GATES, ComposeAction, ContactGate, ResidualLowPass


def base_kind(cfg: DictConfig) -> str:
    return "zero" if cfg.algo.stage == "imitator" else str(cfg.base.kind)


def load_imitator(cfg: DictConfig) -> dict | None:
    if base_kind(cfg) != "imitator":
        return None
    return C.load_export(cfg.base.checkpoint)


def build_policy(cfg: DictConfig, env, imitator: dict | None = None, actor=None):
    """(policy, actor, compose) for ``env``'s base env; ``actor`` reuses trained weights."""
    algo, be = cfg.algo, env.base_env
    r = algo.residual
    check_tactile_free(cfg)
    obs_dim = env.observation_spec[K.OBSERVATION].shape[-1]
    gate = contact_gate(cfg, env)
    if actor is None:
        actor = make_actor(obs_dim, be.num_hands, algo.actor_cells, r.wrist, r.log_std_init, r.init_gain,
                           gated=gate is not None)
    compose = ComposeAction(be.num_hands, r.finger_scale, r.wrist_scale, r.wrist, gated=gate is not None)
    kind = base_kind(cfg)
    params = force_settings(cfg.base) if kind == "force" else None
    base = make_base(kind, be, imitator, params)
    alpha = float(r.smoothing)
    lowpass = ResidualLowPass(alpha) if alpha > 0.0 else None
    return make_policy(base, actor, compose, gate, lowpass), actor, compose


def tactile_paths(cfg: DictConfig) -> list[str]:
    """The options through which a policy would read the human's tactile signal (F_human)."""
    found = [f"obs.{k} has tactile_target" for k in ("actor", "critic") if "tactile_target" in list(cfg.obs[k])]
    if str(cfg.algo.residual.gate) == "contact":
        found.append("algo.residual.gate=contact (opens on F_human)")
    if str(cfg.algo.residual_l2_gate) == "free":
        found.append("algo.residual_l2_gate=free (picks fingers by F_human)")
    if base_kind(cfg) == "force":
        found.append("base=force (tracks F_human)")
    for name, spec in (cfg.reward.get("terms") or {}).items():
        if spec is not None and spec.get("kernel", name) in TACTILE_KERNELS and float(spec.get("weight", 0)) != 0.0:
            found.append(f"reward.terms.{name} reads F_human")
    return found


def check_tactile_free(cfg: DictConfig) -> None:
    """A reward marked ``tactile: false`` (the kinematic baseline) must get no tactile input or structure."""
    if cfg.reward.get("tactile", True):
        return
    paths = tactile_paths(cfg)
    if paths:
        raise ValueError(f"reward={cfg.reward.name} is tactile-free (reward.tactile=false), but " + "; ".join(paths)
                         + ". Undo those overrides, or set reward.tactile=true to study a tactile-informed variant.")


def contact_gate(cfg: DictConfig, env) -> ContactGate | None:
    """``algo.residual.gate``: ``none`` (the residual acts on every dim) or ``contact`` (:class:`ContactGate`)."""
    r, be = cfg.algo.residual, env.base_env
    if str(r.gate) not in GATES:
        raise KeyError(f"algo.residual.gate: unknown {r.gate!r}; choose one of {GATES}")
    if not is_gated(r, str(cfg.algo.stage)):
        return None
    return ContactGate(be.joint_finger, be.num_hands, bool(r.wrist), float(cfg.reward.tau), float(r.gate_distance))


def export_dict(cfg: DictConfig, env, actor) -> dict:
    be = env.base_env
    return {"format": C.EXPORT_FORMAT, "stage": str(cfg.algo.stage), "base": base_kind(cfg),
            "base_checkpoint": cfg.base.checkpoint,
            "num_hands": be.num_hands, "sides": list(be.sides), "obs_dim": env.observation_spec[K.OBSERVATION].shape[-1],
            "obs": OmegaConf.to_container(cfg.obs, resolve=True), "cells": list(cfg.algo.actor_cells),
            "residual": OmegaConf.to_container(cfg.algo.residual, resolve=True),
            "actor": actor.state_dict(),
            "config": OmegaConf.to_container(cfg, resolve=True)}


def make_policy(base: TensorDictModule, actor: ProbabilisticActor, compose: ComposeAction,
                gate: ContactGate | None = None, lowpass: ResidualLowPass | None = None) -> TensorDictSequential:
    """The collector's policy: base -> (contact gate ->) residual actor -> composed env action (-> residual
    low-pass)."""
    if compose.gated != (gate is not None):
        raise ValueError("make_policy: a contact gate needs a gated ComposeAction and vice versa")
    mods = [base] + ([TensorDictModule(gate, in_keys=[K.TACTILE_TARGET, K.TIP_DISTANCE], out_keys=[K.RESIDUAL_GATE])]
                     if gate is not None else [])
    mods += [actor, TensorDictModule(compose, in_keys=compose.in_keys, out_keys=[K.ACTION])]
    if lowpass is not None:
        mods.append(TensorDictModule(lowpass, in_keys=[K.ACTION, K.BASE_ACTION, K.IS_INIT], out_keys=[K.ACTION]))
    return TensorDictSequential(*mods)


def base_only(policy: TensorDictSequential) -> TensorDictSequential:
    """The composite policy of :func:`make_policy` with a zero residual: base -> action (a zero residual
    moves nothing, gate and low-pass alike, so their inputs are irrelevant)."""
    base = policy.module[0]
    compose = next(m.module for m in policy.module if isinstance(getattr(m, "module", None), ComposeAction))
    zero = TensorDictModule(lambda b: b.new_zeros(*b.shape[:-1], compose.dim), in_keys=[K.BASE_ACTION],
                            out_keys=[K.RESIDUAL])
    act = TensorDictModule(lambda b, r: compose.unclamped(b, r).clamp(-1.0, 1.0), in_keys=[K.BASE_ACTION, K.RESIDUAL],
                           out_keys=[K.ACTION])
    return TensorDictSequential(base, zero, act)

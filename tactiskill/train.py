"""Training: asymmetric PPO of a residual over a frozen base (or the stage-1 imitator), top to bottom.

build env -> build base, actor, critic -> loss, GAE, optimiser -> (resume) -> collect / update loop
(log every reward term, episode outcomes, throughput; checkpoint atomically) -> export -> evaluate.
"""

from __future__ import annotations

import logging
import math
import random
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.collectors import Collector, MultiSyncCollector
from torchrl.envs import EnvCreator, ExplorationType
from torchrl.modules import ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE
from tqdm import tqdm

from . import checkpoint as C
from . import keys as K
from .envs.factory import make_env, prepare_splits
from .envs.tracking_env import FAILURE_CAUSES
from .loggers import RunLogger
from .objectives.policy import (GATES, BoundsLoss, ComposeAction, ContactGate, CorrelatedNoise, GripSynergy, ResidualPrior,
                                has_grip, is_gated, make_actor, make_base, make_critic, make_policy, noise_rho,
                                normalizers, residual_dim)
from .objectives.ppo import LRSchedule, kl_key, make_loss, make_optimizer, update

log = logging.getLogger(__name__)
STAGES = ("residual", "imitator")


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
    obs_dim = env.observation_spec[K.OBSERVATION].shape[-1]
    grip = grip_synergy(cfg, env)
    gate = contact_gate(cfg, env, grip=grip is not None)
    rho = noise_rho(r)
    noise = CorrelatedNoise(residual_dim(be.num_hands, bool(r.wrist), grip is not None), rho) if rho > 0.0 else None
    if actor is None:
        actor = make_actor(obs_dim, be.num_hands, algo.actor_cells, r.wrist, r.log_std_init, r.init_gain,
                           gated=gate is not None, grip=grip is not None, noise=rho > 0.0)
    compose = ComposeAction(be.num_hands, r.finger_scale, r.wrist_scale, r.wrist, grip, gated=gate is not None)
    base = make_base(base_kind(cfg), be, float(cfg.base.grip), imitator)
    return make_policy(base, actor, compose, gate, noise), actor, compose


def grip_synergy(cfg: DictConfig, env) -> GripSynergy | None:
    """``algo.residual.grip_scale`` (rad/N per unit; 0: off): the residual's grip unit per hand."""
    r, be = cfg.algo.residual, env.base_env
    scale = float(r.get("grip_scale", 0.0) or 0.0)
    if scale < 0.0:
        raise ValueError(f"algo.residual.grip_scale must be >= 0 (rad/N per unit; 0: off), got {scale}")
    if not has_grip(r, str(cfg.algo.stage)):
        return None
    return GripSynergy(be.joint_finger, be.flex_mask, be.q_lower, be.q_upper, be.num_hands, scale)


def contact_gate(cfg: DictConfig, env, grip: bool = False) -> ContactGate | None:
    """``algo.residual.gate``: ``none`` (the residual acts on every dim) or ``contact`` (:class:`ContactGate`;
    ``grip``: the residual ends with grip units, which it passes)."""
    r, be = cfg.algo.residual, env.base_env
    kind = str(r.get("gate", "none"))
    if kind not in GATES:
        raise KeyError(f"algo.residual.gate: unknown {kind!r}; choose one of {GATES}")
    if not is_gated(r, str(cfg.algo.stage)):
        return None  # configs from before the gate existed have no gate key and end here
    # every config with gate=contact has gate_distance and gate_floor (conf/algo/residual.yaml): no second default
    return ContactGate(be.joint_finger, be.num_hands, bool(r.wrist), float(cfg.reward.tau),
                       float(r.gate_distance), float(r.gate_floor), grip=grip)


def export_dict(cfg: DictConfig, env, actor) -> dict:
    be = env.base_env
    return {"format": C.EXPORT_FORMAT, "stage": str(cfg.algo.stage), "base": base_kind(cfg),
            "base_grip": float(cfg.base.grip), "base_checkpoint": cfg.base.get("checkpoint"),
            "num_hands": be.num_hands, "sides": list(be.sides), "obs_dim": env.observation_spec[K.OBSERVATION].shape[-1],
            "obs": OmegaConf.to_container(cfg.obs, resolve=True), "cells": list(cfg.algo.actor_cells),
            "residual": OmegaConf.to_container(cfg.algo.residual, resolve=True),
            "actor": actor.state_dict(),
            "config": OmegaConf.to_container(cfg, resolve=True)}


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
    critic = make_critic(env.observation_spec[K.CRITIC_OBSERVATION].shape[-1], algo.critic_cells)
    loss, gae = make_loss(actor, critic, algo)
    bounds = BoundsLoss(compose, float(algo.get("bounds_loss_coef", 1.0)))
    prior = ResidualPrior(be.joint_finger, be.num_hands, bool(algo.residual.wrist), str(algo.get("residual_l2_gate", "all")),
                          float(cfg.reward.tau), float(algo.get("residual_l2_coef", 0.0)), grip=compose.grip is not None)
    return Learner(critic, loss, gae, make_optimizer(loss, algo), bounds, prior, algo)


def _collector(cfg: DictConfig, env, policy, frames_per_batch: int):
    workers = int(cfg.algo.collector.workers)
    # the policy is feed-forward (no recurrent state): the collector must not add env transforms
    if workers <= 1:
        return Collector(env, policy, frames_per_batch=frames_per_batch, total_frames=-1,
                         exploration_type=ExplorationType.RANDOM, auto_register_policy_transforms=False)
    n = int(cfg.env.num_envs)
    if n % workers:
        raise ValueError(f"env.num_envs={n} must be divisible by algo.collector.workers={workers}")
    make = EnvCreator(lambda: make_env(cfg=cfg, num_envs=n // workers, seed=int(cfg.seed)))
    return MultiSyncCollector([make] * workers, policy, frames_per_batch=frames_per_batch, total_frames=-1,
                              exploration_type=ExplorationType.RANDOM, auto_register_policy_transforms=False)


def batch_stats(data, terms: list[str]) -> dict[str, float]:
    nxt = data["next"]
    out = {"reward/total": float(nxt[K.REWARD].mean())}
    for t in terms:
        out[f"reward/{t}"] = float(nxt[K.reward_key(t)].mean())
    done = nxt[K.DONE].reshape(-1)
    n_done = int(done.sum())
    out["episode/count"] = n_done
    if n_done:
        out["episode/success_rate"] = float((nxt[K.SUCCESS].reshape(-1) & done).sum()) / n_done
        cause = nxt[K.FAILURE_CAUSE].reshape(-1)[done]
        for code, name in enumerate(FAILURE_CAUSES[1:], start=1):
            out[f"episode/fail_{name}"] = float((cause == code).sum()) / n_done
    out["episode/frame_mean"] = float(nxt[K.FRAME].float().mean())
    return out


def train(cfg: DictConfig, run_dir: Path) -> dict:
    if cfg.algo.stage not in STAGES:
        raise KeyError(f"algo.stage: unknown {cfg.algo.stage!r}; choose one of {STAGES}")
    run_dir = Path(run_dir)
    ckpt_path = run_dir / C.CHECKPOINT
    state = C.load(ckpt_path) if (cfg.get("resume") and ckpt_path.is_file()) else None
    seed = int(cfg.seed)
    # one torch thread while collecting (the physics thread pool owns the cores; small tensor ops with
    # several OpenMP threads spin against it and run ~4x slower), all of them for the update
    collect_threads, update_threads = 1, torch.get_num_threads()
    torch.set_num_threads(collect_threads)
    torch.manual_seed(seed)
    np.random.seed(seed)
    random.seed(seed)

    # env, modules, loss (the training and evaluation splits retargeted first, in parallel)
    prepare_splits(cfg, [None, *cfg.experiment.eval_splits])
    env = make_env(cfg=cfg, seed=seed)
    policy, actor, compose = build_policy(cfg, env, load_imitator(cfg))
    learner = make_learner(cfg, env, actor, compose)
    critic, optim = learner.critic, learner.optim
    sched = LRSchedule(optim, str(cfg.algo.lr_schedule), float(cfg.algo.lr), float(cfg.algo.kl_target))
    kl_stat = kl_key(cfg.algo)
    actor_norm, critic_norm = normalizers(actor, critic)

    def update_norms(data):
        actor_norm.update(data[K.OBSERVATION])
        critic_norm.update(data[K.CRITIC_OBSERVATION])

    gen = torch.Generator().manual_seed(seed)
    frames, it, elapsed = 0, 0, 0.0
    if state is not None:
        actor.load_state_dict(state["actor"])
        critic.load_state_dict(state["critic"])
        optim.load_state_dict(state["optim"])
        sched.load_state_dict(state["sched"])
        C.set_rng_state(state["rng"])
        gen.set_state(state["update_rng"])
        env.base_env._rng.set_state(state["env_rng"])
        env.base_env.env_steps = int(state["env_steps"])
        frames, it, elapsed = int(state["frames"]), int(state["iteration"]), float(state["elapsed"])
        log.info("resumed %s at iteration %d (%d frames)", run_dir, it, frames)
    logger = RunLogger(cfg, run_dir, run_id=state["run_id"] if state else None)
    if state is None:
        logger.hparams(cfg)

    n = int(env.batch_size[0])
    fpb = int(cfg.algo.frames_per_batch)
    if fpb % n:
        raise ValueError(f"algo.frames_per_batch={fpb} must be a multiple of env.num_envs={n}")
    total = int(cfg.experiment.total_frames)
    terms = env.base_env.reward.active_terms
    log.info("reward terms:\n%s", env.base_env.reward.table())
    collector = _collector(cfg, env, policy, fpb)

    def save_checkpoint():
        C.save(ckpt_path, {"actor": actor.state_dict(), "critic": critic.state_dict(), "optim": optim.state_dict(),
                           "sched": sched.state_dict(), "rng": C.rng_state(), "update_rng": gen.get_state(),
                           "env_rng": env.base_env._rng.get_state(), "env_steps": env.base_env.env_steps,
                           "frames": frames, "iteration": it, "elapsed": elapsed, "run_id": logger.run_id,
                           "config": OmegaConf.to_container(cfg, resolve=True)})

    bar = tqdm(total=total, initial=min(frames, total), unit="frame", dynamic_ncols=True,
               mininterval=2.0 if sys.stderr.isatty() else 30.0,
               desc=f"{cfg.algo.stage}:{cfg.reward.name}")
    batches = iter(collector)  # one iterator for the whole run (a multi-process collector cannot restart)
    if state is None and frames < total:  # normaliser statistics from one batch of the initial policy
        update_norms(next(batches))
        collector.update_policy_weights_()
    reporter = None
    if cfg.get("optuna") is not None:  # launched as a trial of an Optuna sweep
        from .search import TrialReporter

        reporter = TrialReporter(cfg.optuna)
    pruned = False
    t_last = time.perf_counter()
    stats: dict[str, float] = {}
    for data in batches if frames < total else ():
        t_collect = time.perf_counter() - t_last
        t0 = time.perf_counter()
        torch.set_num_threads(update_threads)
        train_stats = learner.update(data, gen)
        torch.set_num_threads(collect_threads)
        update_norms(data)  # after the update: the batch's log-probs were computed with the old statistics
        t_update = time.perf_counter() - t0
        collector.update_policy_weights_()
        frames += data.numel()
        it += 1
        lr = sched.step(train_stats[kl_stat], frames / max(total, 1))
        dt = time.perf_counter() - t_last
        elapsed += dt
        stats = batch_stats(data, terms)
        stats.update({f"train/{k}": v for k, v in train_stats.items()})
        stats.update({"train/lr": lr, "train/curriculum": env.base_env.curriculum_scale(),
                      "train/residual_std": float(data["scale"].mean()),
                      "perf/fps": data.numel() / dt, "perf/collect_fps": data.numel() / max(t_collect, 1e-9),
                      "perf/update_s": t_update, "perf/iteration": it})
        if not all(math.isfinite(v) for k, v in train_stats.items() if k not in ("kl_approx", "kl", "clip_fraction")):
            raise FloatingPointError(f"training diverged at iteration {it}: {train_stats}")
        logger.log(stats, frames)
        bar.update(data.numel())
        bar.set_postfix(fps=f"{stats['perf/fps']:.0f}", R=f"{stats['reward/total']:.2f}",
                        succ=f"{stats.get('episode/success_rate', float('nan')):.2f}", refresh=False)
        every = int(cfg.experiment.eval_every)
        if every and it % every == 0:
            from .evaluate import evaluate_policy

            split = cfg.experiment.eval_splits[0] if reporter is None else reporter.split
            res = evaluate_policy(cfg, actor, splits=[split], with_base=False)
            logger.log({f"eval/{k}": v for k, v in res["policy"][split].items()}, frames)
            if reporter is not None and reporter.report(res["policy"][split][reporter.key], frames):
                log.info("optuna: trial %s pruned at %d frames", cfg.optuna.trial, frames)
                pruned = True
                save_checkpoint()
                break
        if it % int(cfg.experiment.checkpoint_every) == 0 or frames >= total:
            save_checkpoint()
        if frames >= total:
            break
        t_last = time.perf_counter()
    bar.close()
    collector.shutdown()
    save_checkpoint()
    C.save(run_dir / C.EXPORT, export_dict(cfg, env, actor))
    env.close()
    log.info("trained %d frames in %.0f s (%.0f frames/s); checkpoint %s, policy %s", frames, elapsed,
             frames / max(elapsed, 1e-9), ckpt_path, run_dir / C.EXPORT)
    return {"frames": frames, "iterations": it, "elapsed_s": elapsed, "logger": logger, "last": stats, "pruned": pruned}

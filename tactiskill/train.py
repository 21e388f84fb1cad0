"""Training: asymmetric PPO of a residual over a frozen base (or the stage-1 imitator), top to bottom.

build env -> build base, actor, critic -> loss, GAE, optimiser -> (resume) -> collect / update loop
(log every reward term, episode outcomes, throughput; checkpoint atomically) -> export -> evaluate.
"""

from __future__ import annotations

import json
import logging
import math
import random
import sys
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from . import checkpoint as C
from . import keys as K
from .collect import make_collector, start_overlap, update_threads
from .envs.factory import make_env, prepare_splits
from .envs.config import FAILURE_CAUSES
from .io import atomic_write_text
from .loggers import RunLogger
from .objectives.learner import make_learner
from .objectives.ppo import LRSchedule, kl_key
from .policies.factory import build_policy, export_dict, load_imitator
from .policies.networks import normalizers
from .provenance import INPUTS
from .rundir import cut_curves
from .timing import phase

log = logging.getLogger(__name__)
STAGES = ("residual", "imitator")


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
    state = C.load(ckpt_path) if (cfg.resume and ckpt_path.is_file()) else None
    seed = int(cfg.seed)
    # one torch thread while collecting (the physics thread pool owns the cores; small tensor ops with
    # several OpenMP threads spin against it and run ~4x slower), all of them for the update (one fewer
    # beside an overlapping collection process: collect.update_threads)
    collect_threads, n_update = 1, update_threads(cfg, torch.get_num_threads())
    torch.set_num_threads(collect_threads)
    torch.manual_seed(seed)
    np.random.seed(seed)
    random.seed(seed)

    # env, modules, loss (the training and evaluation splits retargeted first, in parallel)
    inputs = prepare_splits(cfg, [None, *cfg.experiment.eval_splits])
    if inputs is not None:  # what the references rest on, to tell two runs' inputs apart (the evaluation copies it)
        atomic_write_text(run_dir / INPUTS, json.dumps(inputs, indent=2))
    started = start_overlap(cfg)  # (algo.collector.overlap) its process builds its env beside this one's
    env = make_env(cfg=cfg, seed=seed)
    policy, actor, compose = build_policy(cfg, env, load_imitator(cfg))
    policy.to(cfg.device)  # the actor (and the base's bank tensors) where the update runs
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
    if cfg.resume:  # the curves end where the checkpoint does (none: at 0): the steps after it are logged again
        cut_curves(run_dir / "logs" / "csv" / "scalars", frames)
    logger = RunLogger(cfg, run_dir, run_id=state["run_id"] if state else None)
    if state is None:
        logger.hparams(cfg)

    fpb = int(env.batch_size[0]) * int(cfg.algo.horizon)  # frames per iteration
    total = int(cfg.experiment.total_frames)
    terms = env.base_env.reward.active_terms
    log.info("reward terms:\n%s", env.base_env.reward.table())
    collector = make_collector(cfg, env, policy, fpb, actor, started)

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
        reporter.record_run_dir(run_dir, int(cfg.seed))
    pruned = False
    t_last = time.perf_counter()
    stats: dict[str, float] = {}
    for data in batches if frames < total else ():
        if reporter is not None and reporter.sibling_pruned():  # this trial's reporting seed was pruned
            log.info("optuna: trial %s pruned (its first seed) at %d frames", cfg.optuna.trial, frames)
            pruned = True
            save_checkpoint()
            break
        t_collect = time.perf_counter() - t_last
        t0 = time.perf_counter()
        torch.set_num_threads(n_update)
        train_stats = learner.update(data, gen)
        torch.set_num_threads(collect_threads)
        update_norms(data)  # after the update: the batch's log-probs were computed with the old statistics
        env.base_env.reward.check()  # an accelerator env defers its per-step finiteness check to here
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
            from .evaluation.evaluate import evaluate_policy

            split = cfg.experiment.eval_splits[0] if reporter is None else reporter.split
            with phase("evaluation"):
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

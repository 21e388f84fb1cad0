"""End-to-end training throughput (collect with the policy + PPO update) vs env-only stepping, and a
profile of where a training iteration's time goes.

    python benchmarks/train_throughput.py [--worlds 128] [--iterations 8] [--robot inspire] [--no-profile] [overrides]

Env-only: the same transformed env stepped with the PD-replay base action (terminations and resets
on, as in training). Training: the quickstart's TorchRL collector + PPO update (the train module's
``make_learner``: ``ClipPPOLoss``, value normalisation, the two-group optimiser, the mean penalties;
``algo`` defaults), after one warm-up iteration. Both in the same process, so the ratio is the
fraction of env throughput that survives policy inference, storage and learning. The first iterations of
a run are faster than its average (the quickstart: 2996 frames/s over iterations 1-16 here, 1943 over its
whole run): compare configurations at the same ``--iterations``; a run's ``perf/fps`` curve is its own figure.

The profile (first robot and world count) times the phases of the same training iterations: collection
(physics, observation transforms, policy inference), GAE, the minibatches' forward pass, backward pass,
gradient clipping and optimiser step; the update's achieved GFLOP/s (the actor's and critic's linear
layers, forward plus twice that backward) against a 2048 x 2048 matmul on the same threads in the same
process; and the process's CPU time over wall time (100 % = one core busy).
"""

from __future__ import annotations

import tactiskill  # noqa: F401  (first: its CPU-kernel pin must precede numpy and torch, as in a run)

import argparse
import os
import resource
import time
from pathlib import Path

import torch

from tactiskill import keys as K
from tactiskill.config import compose_config
from tactiskill.envs.factory import make_env
from tactiskill.objectives import ppo
from tactiskill.objectives.learner import make_learner
from tactiskill.policies.factory import build_policy
from tactiskill.collect import make_collector, update_threads


def env_only(env, steps: int) -> float:
    be = env.base_env
    td = env.reset()
    t = time.perf_counter()
    for _ in range(steps):
        td[K.ACTION] = be.base_action()
        _, td = env.step_and_maybe_reset(td)
    return be.num_envs * steps / (time.perf_counter() - t)


class PhaseTimer:
    """Wall time per phase of the PPO update, by wrapping the calls ``objectives.ppo.update`` makes."""

    def __init__(self, learner):
        self.t = {k: 0.0 for k in ("gae", "forward", "backward", "clip", "optimiser")}
        self.on = False
        self._patches = []

        def timed(phase, fn):
            def call(*a, **k):
                if not self.on:
                    return fn(*a, **k)
                t = time.perf_counter()
                try:
                    return fn(*a, **k)
                finally:
                    self.t[phase] += time.perf_counter() - t
            return call

        self._patch(ppo, "minibatch_loss", timed("forward", ppo.minibatch_loss))
        self._patch(torch.Tensor, "backward", timed("backward", torch.Tensor.backward))
        self._patch(torch.nn.utils, "clip_grad_norm_", timed("clip", torch.nn.utils.clip_grad_norm_))
        self._patch(learner.optim, "step", timed("optimiser", learner.optim.step))
        self._patch(learner.gae, "forward", timed("gae", learner.gae.forward))

    def _patch(self, obj, name, fn):
        self._patches.append((obj, name, getattr(obj, name)))
        setattr(obj, name, fn)

    def restore(self):
        for obj, name, fn in reversed(self._patches):
            setattr(obj, name, fn)


def linear_flops(*modules) -> int:
    """Multiply-adds x 2 of one sample's forward pass through every ``nn.Linear`` of ``modules``."""
    return sum(2 * m.in_features * m.out_features for mod in modules for m in mod.modules()
               if isinstance(m, torch.nn.Linear))


def matmul_gflops(threads: int, n: int = 2048, reps: int = 5) -> float:
    torch.set_num_threads(threads)
    a, b = torch.randn(n, n), torch.randn(n, n)
    a @ b
    t = time.perf_counter()
    for _ in range(reps):
        a @ b
    return 2 * n**3 * reps / (time.perf_counter() - t) / 1e9


def training(cfg, env, iterations: int, profile: bool = False) -> dict:
    policy, actor, compose = build_policy(cfg, env)
    learner = make_learner(cfg, env, actor, compose)
    gen = torch.Generator().manual_seed(0)
    threads = update_threads(cfg, torch.get_num_threads())  # as train.py
    timer = PhaseTimer(learner) if profile else None
    col = make_collector(cfg, env, policy, env.base_env.num_envs * int(cfg.algo.horizon), actor)
    frames, t_update, t0, cpu0 = 0, 0.0, None, None
    try:
        for i, data in enumerate(col):
            if i == 1:
                t0, frames, t_update, cpu0 = time.perf_counter(), 0, 0.0, _cpu()
                if timer is not None:
                    timer.on = True
            tu = time.perf_counter()
            torch.set_num_threads(threads)
            learner.update(data, gen)
            torch.set_num_threads(1)
            col.update_policy_weights_()
            t_update += time.perf_counter() - tu
            frames += data.numel()
            if i == iterations:
                break
        wall, cpu = time.perf_counter() - t0, _cpu() - cpu0
    finally:
        col.shutdown()
        if timer is not None:
            timer.restore()
    out = {"fps": frames / wall, "update_share": t_update / wall, "wall": wall, "cpu": cpu / wall, "frames": frames,
           "update_s": t_update, "overlap": bool(cfg.algo.collector.overlap)}
    if timer is not None:
        out["phases"] = dict(timer.t)
        epochs = int(cfg.algo.epochs)
        out["update_flop"] = 3 * epochs * frames * linear_flops(actor, learner.critic)  # fwd + 2x bwd per epoch
        out["threads"] = threads
    return out


def _cpu() -> float:
    """CPU seconds (user + system) of this process, its finished children and its live ones (the collection
    processes of ``algo.collector.workers`` / ``overlap``, read from /proc where there is one)."""
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime + _live_children_cpu(os.getpid())


def _live_children_cpu(pid: int) -> float:
    tick, total = os.sysconf("SC_CLK_TCK"), 0.0
    try:
        kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except OSError:
        return 0.0
    for kid in kids:
        try:
            fields = Path(f"/proc/{kid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:  # ended meanwhile: counted in RUSAGE_CHILDREN once reaped
            continue
        total += (int(fields[11]) + int(fields[12])) / tick + _live_children_cpu(int(kid))
    return total


def print_profile(p: dict) -> None:
    wall, ph = p["wall"], p["phases"]
    wait = "waiting for the collection process" if p["overlap"] else "collection (physics, transforms, policy)"
    rows = [(wait, wall - p["update_s"]), ("update: GAE", ph["gae"]),
            ("update: minibatch forward (loss)", ph["forward"]), ("update: backward", ph["backward"]),
            ("update: gradient clipping", ph["clip"]), ("update: optimiser step", ph["optimiser"]),
            ("update: other (batching, statistics)", p["update_s"] - sum(ph.values()))]
    print(f"\nprofile over {p['frames']} frames, {wall:.1f} s wall:")
    for name, t in rows:
        print(f"  {name:<44}{t:>8.2f} s {100 * t / wall:>6.1f} %")
    net = ph["forward"] + ph["backward"]
    achieved = p["update_flop"] / net / 1e9
    peak = matmul_gflops(p["threads"])
    torch.set_num_threads(1)
    print(f"  update linear layers: {p['update_flop'] / 1e9:.1f} GFLOP in {net:.2f} s forward + backward = "
          f"{achieved:.1f} GFLOP/s; a 2048x2048 matmul on {p['threads']} threads: {peak:.1f} GFLOP/s "
          f"(ratio {achieved / peak:.2f})")
    print(f"  CPU utilisation while training: {100 * p['cpu']:.0f} % of one core ({os.cpu_count()} cores here)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--worlds", type=int, nargs="+", default=[None], help="default: the config's env.num_envs")
    ap.add_argument("--iterations", type=int, default=8)
    ap.add_argument("--robot", nargs="+", default=["inspire", "inspire_bimanual"])
    ap.add_argument("--no-profile", action="store_true", help="skip the phase profile")
    ap.add_argument("overrides", nargs="*", help="Hydra-style config overrides, e.g. algo.collector.workers=2")
    args = ap.parse_args()
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    print(f"{'robot':<18}{'N':>6}{'env-only steps/s':>18}{'training frames/s':>19}{'ratio':>7}{'update share':>14}"
          f"{'CPU':>7}")
    first = None
    for robot in args.robot:
        for n in args.worlds:
            cfg = compose_config([f"robot={robot}", *([f"env.num_envs={n}"] if n else []), *args.overrides])
            n = int(cfg.env.num_envs)
            env = make_env(cfg=cfg)
            raw = env_only(env, 32 * args.iterations // 2)
            torch.set_num_threads(threads)  # training() reads the update's thread count from torch
            r = training(cfg, env, args.iterations, profile=first is None and not args.no_profile)
            torch.set_num_threads(1)
            env.close()
            first = first or r
            print(f"{robot:<18}{n:>6}{raw:>18.0f}{r['fps']:>19.0f}{r['fps'] / raw:>7.2f}{100 * r['update_share']:>13.0f}%"
                  f"{100 * r['cpu']:>6.0f}%", flush=True)
    if first is not None and "phases" in first:
        print_profile(first)


if __name__ == "__main__":
    main()

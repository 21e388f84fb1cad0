"""End-to-end training throughput (collect with the policy + PPO update) vs env-only stepping.

    python benchmarks/train_throughput.py [--worlds 64] [--iterations 8] [--robot inspire]

Env-only: the same transformed env stepped with the PD-replay base action (terminations and resets
on, as in training). Training: the quickstart's TorchRL collector + PPO update (the train module's
``make_learner``: ``ClipPPOLoss``, value normalisation, the two-group optimiser, the mean penalties;
``algo`` defaults), after one warm-up iteration. Both in the same process, so the ratio is the
fraction of env throughput that survives policy inference, storage and learning.
"""

from __future__ import annotations

import argparse
import time

import torch

from tactiskill import keys as K
from tactiskill.config import compose_config
from tactiskill.envs.factory import make_env
from tactiskill.objectives.learner import make_learner
from tactiskill.policies.factory import build_policy
from tactiskill.train import _collector


def env_only(env, steps: int) -> float:
    be = env.base_env
    td = env.reset()
    t = time.perf_counter()
    for _ in range(steps):
        td[K.ACTION] = be.base_action()
        _, td = env.step_and_maybe_reset(td)
    return be.num_envs * steps / (time.perf_counter() - t)


def training(cfg, env, iterations: int) -> tuple[float, float]:
    policy, actor, compose = build_policy(cfg, env)
    learner = make_learner(cfg, env, actor, compose)
    gen = torch.Generator().manual_seed(0)
    threads = torch.get_num_threads()
    col = _collector(cfg, env, policy, env.base_env.num_envs * int(cfg.algo.horizon))
    frames, t_update, t0 = 0, 0.0, None
    for i, data in enumerate(col):
        if i == 1:
            t0, frames, t_update = time.perf_counter(), 0, 0.0
        tu = time.perf_counter()
        torch.set_num_threads(threads)
        learner.update(data, gen)
        torch.set_num_threads(1)
        t_update += time.perf_counter() - tu
        frames += data.numel()
        if i == iterations:
            break
    col.shutdown()
    wall = time.perf_counter() - t0
    return frames / wall, t_update / wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--worlds", type=int, nargs="+", default=[64])
    ap.add_argument("--iterations", type=int, default=8)
    ap.add_argument("--robot", nargs="+", default=["inspire", "inspire_bimanual"])
    args = ap.parse_args()
    torch.set_num_threads(1)
    print(f"{'robot':<18}{'N':>6}{'env-only steps/s':>18}{'training frames/s':>19}{'ratio':>7}{'update share':>14}")
    for robot in args.robot:
        for n in args.worlds:
            cfg = compose_config([f"robot={robot}", f"env.num_envs={n}"])
            env = make_env(cfg=cfg)
            raw = env_only(env, 32 * args.iterations // 2)
            fps, share = training(cfg, env, args.iterations)
            env.close()
            print(f"{robot:<18}{n:>6}{raw:>18.0f}{fps:>19.0f}{fps / raw:>7.2f}{100 * share:>13.0f}%", flush=True)


if __name__ == "__main__":
    main()

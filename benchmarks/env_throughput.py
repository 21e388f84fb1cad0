"""Env steps/s of the full pipeline (physics, transforms, reward) vs raw physics of the same model.

    python benchmarks/env_throughput.py [--worlds 64 256 1024] [--steps 30] [--root <dataset>]

Raw physics is a plain Python loop of ``mj_step(m, d, nstep=substeps)`` over copies of the env's own
``MjData`` (same states and contacts) with the same controls; the pipeline is
``TransformedEnv.step`` (PD-replay actions, all observation transforms, every reward term) followed by
``step_mdp``. Episodes that end are reset as in training (partial resets).
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
import torch

from tactiskill.envs.factory import compose_config, make_env


def raw_physics(model, states, substeps: int, steps: int, ctrl: np.ndarray) -> float:
    """Plain loop over copies of the env's own worlds (same contacts), same controls."""
    datas = []
    for src in states:
        d = mujoco.MjData(model)
        mujoco.mj_copyData(d, model, src)
        datas.append(d)
    n = len(datas)
    t = time.perf_counter()
    for _ in range(steps):
        for i, d in enumerate(datas):
            d.ctrl[:] = ctrl[i]
            mujoco.mj_step(model, d, nstep=substeps)
    return n * steps / (time.perf_counter() - t)


def pipeline(env, steps: int) -> float:
    base = env.base_env
    td = env.reset()
    for _ in range(3):
        td["action"] = base.base_action()
        td = env.step_mdp(env.step(td))
    t = time.perf_counter()
    for _ in range(steps):
        td["action"] = base.base_action()
        td = env.step(td)
        done = td["next", "done"]
        td = env.step_mdp(td)
        if done.any():
            td["_reset"] = done
            td = env.reset(td)
    return base.num_worlds * steps / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--worlds", type=int, nargs="+", default=[64, 256, 1024])
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--root", default=None)
    ap.add_argument("--max-sequences", type=int, default=4)
    args = ap.parse_args()
    torch.set_num_threads(1)
    print(f"{'robot':<18}{'N':>6}{'pipeline env-steps/s':>22}{'raw physics steps/s':>21}{'ratio':>7}")
    for robot in ("inspire", "inspire_bimanual"):
        ov = [f"robot={robot}", f"dataset.max_sequences={args.max_sequences}", "dataset.split=null"]
        if args.root:
            ov.append(f"dataset.root={args.root}")
        cfg = compose_config(ov)
        for n in args.worlds:
            env = make_env(cfg=cfg, num_envs=n)
            fast = pipeline(env, args.steps)
            ctrl = env.base_env.backend.ctrl.copy()
            raw = raw_physics(env.mj_model, env.base_env.backend.datas, env.base_env.cfg.substeps, args.steps, ctrl)
            env.base_env.backend.close()
            print(f"{robot:<18}{n:>6}{fast:>22.0f}{raw:>21.0f}{fast / raw:>7.2f}", flush=True)


if __name__ == "__main__":
    main()

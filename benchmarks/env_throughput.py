"""Env steps/s of the full pipeline (physics, transforms, reward) vs raw physics of the same model.

    python benchmarks/env_throughput.py [--worlds 64 256 1024] [--steps 100] [--repeats 3] [--root <dataset>]
    python benchmarks/env_throughput.py --backend warp --device cuda:0 --worlds 1024 4096 8192 [--robot inspire]

Raw physics is a plain single-threaded Python loop of ``mj_step(m, d, nstep=substeps)`` started from the
pipeline's own initial states and fed the controls and wrist targets the pipeline applied; the pipeline is
``TransformedEnv.step`` (PD-replay actions, all observation transforms, every reward term) followed by
``step_mdp``, from frame 0 with terminations off (``--steps`` stays below the demos' length), so both
paths integrate the same trajectories; reset cost is not part of either figure. Each figure is the best
of ``--repeats`` timed runs (as ``timeit`` reports), which damps the noise of a shared 2-core machine;
the raw loop replays the same recorded controls each time. With ``--backend warp`` the pipeline runs on
MuJoCo Warp on ``--device`` and the raw figure is ``mujoco_warp.step`` alone on the same device data
(no host transfer, no env work).
"""

from __future__ import annotations

import tactiskill  # noqa: F401  (first: its CPU-kernel pin must precede numpy and torch, as in a run)

import argparse
import time

import mujoco
import torch

from tactiskill.config import compose_config
from tactiskill.envs.factory import make_env


def raw_physics(model, states, controls, substeps: int) -> float:
    """A plain single-threaded ``mj_step`` loop from the same initial states with the same recorded
    controls and wrist targets (no observation, reward or reset work); steps/s."""
    datas = []
    for s, xfrc in states:
        d = mujoco.MjData(model)
        mujoco.mj_setState(model, d, s, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        d.xfrc_applied[:] = xfrc
        datas.append(d)
    t = time.perf_counter()
    for ctrl, mpos, mquat in controls:
        for i, d in enumerate(datas):
            d.ctrl[:] = ctrl[i]
            d.mocap_pos[:] = mpos[i]
            d.mocap_quat[:] = mquat[i]
            mujoco.mj_step(model, d, nstep=substeps)
    return len(datas) * len(controls) / (time.perf_counter() - t)


def raw_warp(backend, steps: int) -> float:
    """``mujoco_warp.step`` alone, ``substeps`` per env step, on the backend's device data; env steps/s."""
    wp, mjw = backend._wp, backend._mjw
    with wp.ScopedDevice(backend.device):
        for _ in range(backend.substeps):
            mjw.step(backend._m, backend._d)
        wp.synchronize()
        t = time.perf_counter()
        for _ in range(steps * backend.substeps):
            mjw.step(backend._m, backend._d)
        wp.synchronize()
    return backend.num_envs * steps / (time.perf_counter() - t)


def pipeline(env, steps: int, record: bool = True):
    """Full env steps/s from frame 0; also returns the initial states and the per-step controls it applied
    (``record``: the CPU raw loop replays them; the device path records nothing, which would copy to the host)."""
    base = env.base_env
    td = env.reset()
    for _ in range(3):
        td["action"] = base.base_action()
        td = env.step_mdp(env.step(td))
    be = base.backend
    states = [(be.state[i].copy(), be.xfrc[i].copy()) for i in range(base.num_envs)] if record else None
    controls = []
    sync = torch.cuda.synchronize if env.device.type == "cuda" else (lambda: None)
    sync()
    t = time.perf_counter()
    for _ in range(steps):
        td["action"] = base.base_action()
        td = env.step(td)
        if record:
            controls.append((be.ctrl.copy(), be.mocap_pos.copy(), be.mocap_quat.copy()))
        td = env.step_mdp(td)
    sync()
    rate = base.num_envs * steps / (time.perf_counter() - t)
    return rate, states, controls


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--worlds", type=int, nargs="+", default=[64, 256, 1024])
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--root", default=None)
    ap.add_argument("--max-sequences", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per figure; the best is printed")
    ap.add_argument("--backend", choices=("mujoco", "warp"), default="mujoco")
    ap.add_argument("--device", default="cpu", help="--backend warp: the Warp device (cuda:0, cpu)")
    ap.add_argument("--robot", nargs="+", default=["inspire", "inspire_bimanual"])
    args = ap.parse_args()
    torch.set_num_threads(1)
    print(f"{'robot':<18}{'N':>6}{'pipeline env-steps/s':>22}{'raw physics steps/s':>21}{'ratio':>7}")
    for robot in args.robot:
        # no terminations and a start at frame 0, so that the raw loop replays exactly the same motion
        ov = [f"robot={robot}", f"dataset.max_sequences={args.max_sequences}", "dataset.split=null",
              "env.terminate_on_hand=false", "env.terminate_on_object=false", "env.missed_contact=false",
              f"env.backend={args.backend}", f"env.warp_device={args.device}"]
        if args.root:
            ov.append(f"dataset.root={args.root}")
        cfg = compose_config(ov)
        for n in args.worlds:
            env = make_env(cfg=cfg, num_envs=n, eval_mode=True)
            runs = [pipeline(env, args.steps, args.backend != "warp") for _ in range(args.repeats)]  # each from frame 0
            fast, states, controls = max(runs, key=lambda r: r[0])
            if args.backend == "warp":
                raw = max(raw_warp(env.base_env.backend, args.steps) for _ in range(args.repeats))
            else:
                raw = max(raw_physics(env.mj_model, states, controls, env.base_env.cfg.substeps)
                          for _ in range(args.repeats))
            env.base_env.backend.close()
            print(f"{robot:<18}{n:>6}{fast:>22.0f}{raw:>21.0f}{fast / raw:>7.2f}", flush=True)


if __name__ == "__main__":
    main()

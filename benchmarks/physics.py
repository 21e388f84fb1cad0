"""Steps/s of the batched MuJoCo backend vs a plain Python ``mj_step`` loop, same worlds, same run.

    python benchmarks/physics.py [--worlds 64 256 1024] [--steps 40] [--rounds 3] [--threads N]

Scenes: single right hand and bimanual, each with an object squeezed by the closing fingers so the
solver works on real contacts. Both paths start from the same states with the same controls (2
substeps per control step) and read out qpos, qvel and sensordata; the batched path (``mujoco.rollout``
on a C++ thread pool) adds its input packing and blow-up check; the loop steps persistent ``MjData``.
Prints env-steps/s (x2 for physics steps/s) and the ratio batched / loop.
"""

from __future__ import annotations

import tactiskill  # noqa: F401  (first: its CPU-kernel pin must precede numpy and torch, as in a run)

import argparse
import time

import mujoco
import numpy as np
import trimesh

from tactiskill.sim.inspire import rpy_to_quat
from tactiskill.sim.objects import ObjectSpec
from tactiskill.sim.physics import MujocoBackend
from tactiskill.sim.scene import SceneConfig, build_scene


def make_model(bimanual: bool) -> mujoco.MjModel:
    down = tuple(rpy_to_quat((0.0, np.pi / 2, 0.0)))
    hands = ("right", "left") if bimanual else ("right",)
    objs = [ObjectSpec("box_r", trimesh.creation.box([0.05, 0.05, 0.05]), mass=0.1, pos=(0.0, -0.15, 0.025))]
    init = {"right": ((-0.12, -0.15, 0.085), down)}
    if bimanual:
        objs.append(ObjectSpec("cyl_l", trimesh.creation.cylinder(0.025, 0.06), mass=0.1, pos=(0.0, 0.15, 0.03)))
        init["left"] = ((-0.12, 0.15, 0.085), down)
    return build_scene(SceneConfig(hands=hands, objects=objs, hand_init=init)).compile()


def closing_ctrl(model: mujoco.MjModel, n: int) -> np.ndarray:
    ctrl = np.zeros((n, model.nu))
    for i in range(model.nu):
        name = model.actuator(i).name
        if "wrist" in name:
            continue
        lo, hi = model.actuator_ctrlrange[i]
        ctrl[:, i] = lo + 0.8 * (hi - lo)
    return ctrl


def warm(backend: MujocoBackend, ctrl: np.ndarray, steps: int = 60) -> None:
    for _ in range(steps):
        backend.step(ctrl)


def time_batched(backend: MujocoBackend, ctrl: np.ndarray, steps: int) -> float:
    t = time.perf_counter()
    for _ in range(steps):
        backend.step(ctrl)
    return backend.num_envs * steps / (time.perf_counter() - t)


def time_loop(model: mujoco.MjModel, datas, ctrl: np.ndarray, steps: int, substeps: int) -> float:
    """The plain single-threaded loop doing the same work: set ctrl, step, read the same arrays."""
    n, m = len(datas), model
    qpos, qvel, sens = np.zeros((n, m.nq)), np.zeros((n, m.nv)), np.zeros((n, m.nsensordata))
    t = time.perf_counter()
    for _ in range(steps):
        for i, d in enumerate(datas):
            d.ctrl[:] = ctrl[i]
            mujoco.mj_step(model, d, nstep=substeps)
            qpos[i], qvel[i], sens[i] = d.qpos, d.qvel, d.sensordata
    return n * steps / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--worlds", type=int, nargs="+", default=[64, 256, 1024])
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    print(f"{'scene':<10} {'N':>5} {'contacts/world':>14} {'batched env-steps/s':>20} "
          f"{'loop env-steps/s':>17} {'ratio':>6}")
    for bimanual in (False, True):
        model = make_model(bimanual)
        for n in args.worlds:
            backend = MujocoBackend(model, n, substeps=2, num_threads=args.threads)
            ctrl = closing_ctrl(model, n)
            warm(backend, ctrl)
            datas = [backend.data(i) for i in range(n)]  # the loop's persistent copies of the same states
            ncon = np.mean([d.ncon for d in datas])
            fast, slow = [], []
            for _ in range(args.rounds):  # alternate the two paths; medians damp machine noise
                fast.append(time_batched(backend, ctrl, args.steps))
                slow.append(time_loop(model, datas, ctrl, args.steps, 2))
            fast, slow = float(np.median(fast)), float(np.median(slow))
            backend.close()
            print(f"{'bimanual' if bimanual else 'single':<10} {n:>5} {ncon:>14.1f} {fast:>20.0f} "
                  f"{slow:>17.0f} {fast / slow:>6.2f}", flush=True)


if __name__ == "__main__":
    main()

"""A short batched-physics demo: N worlds, each hand reaches over an object, closes and lifts.

It exercises the whole foundation (hand model, scene builder, bounded wrist servo, batched backend,
touch pads) and writes ``demo_forces.png`` (per-finger fingertip touch force of world 0) into the run
directory.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
import trimesh

from .sim.inspire import FINGERS, rpy_to_quat
from .sim.objects import ObjectSpec
from .sim.physics import MujocoBackend
from .sim.scene import HAND_PREFIX, SceneConfig, build_scene

log = logging.getLogger(__name__)
DOWN = tuple(rpy_to_quat((0.0, np.pi / 2, 0.0)))  # palm normal to world -z, fingers to +x


def _scene(hands, actuation, mass):
    objs, init = [], {}
    for side in hands:
        y = -0.15 if side == "right" else 0.15
        objs.append(ObjectSpec(f"can_{side}", trimesh.creation.cylinder(0.025, 0.06, sections=24),
                               mass=mass, pos=(0.0, y, 0.0301)))
        init[side] = ((-0.125, y, 0.15), DOWN)
    return build_scene(SceneConfig(hands=hands, actuation=actuation, objects=objs, hand_init=init)).compile()


def run_demo(cfg, run_dir: Path) -> dict:
    hands, n = tuple(cfg.robot.hands), int(cfg.demo.num_envs)
    model = _scene(hands, cfg.robot.actuation, float(cfg.demo.object_mass))
    backend = MujocoBackend(model, n, substeps=2)
    rng = np.random.default_rng(int(cfg.seed))
    qpos = backend.qpos.copy()
    for s in hands:  # each world starts its object at a slightly different place
        adr = model.joint(f"can_{s}_free").qposadr[0]
        qpos[:, adr:adr + 2] += rng.uniform(-0.01, 0.01, size=(n, 2))
    backend.reset(np.arange(n), qpos=qpos)
    names = [model.actuator(i).name for i in range(model.nu)]
    finger_act = [i for i, a in enumerate(names) if "wrist" not in a]
    rng_lo, rng_hi = model.actuator_ctrlrange[finger_act].T
    steps = int(cfg.demo.seconds * 60)
    forces = []
    mocap = {s: model.body(f"{HAND_PREFIX[s]}wrist_target").mocapid[0] for s in hands}
    start = {s: backend.mocap_pos[:, mocap[s]].copy() for s in hands}
    tips = [model.sensor(f"{HAND_PREFIX[hands[0]]}touch_{f}_tip").adr[0] for f in FINGERS]
    thumb_yaw = [i for i, a in enumerate(names) if a.endswith("thumb_proximal_yaw_joint") or a.endswith("thumb_rotation")]
    t0 = time.perf_counter()
    for k in range(steps):
        t = k / 60.0
        close = np.clip((t - 1.0) / 0.8, 0.0, 1.0)
        ctrl = backend.ctrl.copy()
        ctrl[:, finger_act] = rng_lo + close * 0.9 * (rng_hi - rng_lo)
        ctrl[:, thumb_yaw] = model.actuator_ctrlrange[thumb_yaw, 1]
        mpos = backend.mocap_pos.copy()
        for s in hands:
            mpos[:, mocap[s], 2] = start[s][:, 2] - 0.065 * min(t, 1.0) + 0.06 * np.clip(t - 2.0, 0.0, 1.0)
        bad = backend.step(ctrl, mocap_pos=mpos)
        if bad.any():
            log.warning("worlds %s blew up: %s", np.flatnonzero(bad), [backend.bad_reason[i] for i in np.flatnonzero(bad)])
        forces.append(backend.sensordata[0, tips].copy())
    dt = time.perf_counter() - t0
    can_z = {s: model.joint(f"can_{s}_free").qposadr[0] + 2 for s in hands}  # a free body's frame is its qpos
    lifted = {s: float(np.mean(backend.qpos[:, can_z[s]] > 0.0301 + 0.03)) for s in hands}
    summary = {"worlds": n, "env_steps_per_s": n * steps / dt, "lifted_fraction": lifted,
               "peak_tip_force_N": dict(zip(FINGERS, np.max(forces, axis=0).round(2).tolist()))}
    log.info("demo: %d worlds x %d steps at %.0f env-steps/s; lifted fraction %s; peak tip forces (N) %s",
             n, steps, summary["env_steps_per_s"], lifted, summary["peak_tip_force_N"])
    _plot_forces(np.array(forces), run_dir / "demo_forces.png")
    backend.close()
    return summary


def _plot_forces(forces: np.ndarray, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.arange(len(forces)) / 60.0
    fig, ax = plt.subplots(figsize=(7, 3))
    for i, f in enumerate(FINGERS):
        ax.plot(t, forces[:, i], label=f)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("fingertip touch (N)")
    ax.legend(ncol=5, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

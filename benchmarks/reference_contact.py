"""How close the retargeted reference puts the robot's fingertip pads to the object where the human touches.

    python benchmarks/reference_contact.py [--robot inspire] [--split train] [--stride 3] [--root <dataset>]

For every demo of the split: at every ``--stride``-th frame, the reference qpos (retargeted hand,
demo object pose) is put through MuJoCo collision and each finger's distal link's signed distance to
its object is read with ``mj_geomDistance`` between their collision geoms (what the simulator will
collide). Over the frames where the retargeting marked the finger in tactile contact (the human presses
with it and its fingertip is near the object), prints the median pad gap (> 0: the pad stops short of
the surface, < 0: it is inside), the fraction of such finger-frames within 1 mm of the surface and the
deepest penetration. A reference PD replay can grasp with needs gaps near 0.
"""

from __future__ import annotations

import tactiskill  # noqa: F401  (first: its CPU-kernel pin must precede numpy and torch, as in a run)

import argparse

import mujoco
import numpy as np
import torch

from tactiskill.config import compose_config
from tactiskill.envs.factory import make_env
from tactiskill.sim.inspire import FINGERS
from tactiskill.sim.scene import HAND_PREFIX
from tactiskill.retarget.kinematics import DISTAL_LINKS, collision_geoms


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robot", default="inspire")
    ap.add_argument("--split", default="train")
    ap.add_argument("--stride", type=int, default=3)
    ap.add_argument("--root", default=None)
    ap.add_argument("--override", nargs="*", default=[], help="extra Hydra overrides, e.g. dataset.retarget.pad_squeeze=0.001")
    args = ap.parse_args()
    ov = [f"robot={args.robot}", f"dataset.split={args.split}"] + ([f"dataset.root={args.root}"] if args.root else [])
    env = make_env(cfg=compose_config(ov + args.override), eval_mode=True, per_demo=True)
    be, m, bank = env.base_env, env.mj_model, env.base_env.bank
    d = mujoco.MjData(m)
    fromto = np.zeros(6)
    print(f"{'sequence':<22}{'hand':>6}{'contact finger-frames':>23}{'pad gap mm':>12}{'within 1 mm':>13}"
          f"{'deepest mm':>12}")
    gaps_all = []
    for w, sid in enumerate(bank.ids):
        for h, side in enumerate(bank.sides):
            obj = collision_geoms(m, bank.obj_names[w][h])
            pads = [collision_geoms(m, HAND_PREFIX[side] + DISTAL_LINKS[f]) for f in FINGERS]
            gaps = []
            for t in range(0, int(bank.length[w]), args.stride):
                active = bank.contact[w, t, h].numpy()
                if not active.any():
                    continue
                be.frame[w] = t
                d.qpos[:] = be.reference_qpos(torch.tensor([w]))[0]
                mujoco.mj_kinematics(m, d)
                for f in np.flatnonzero(active):
                    gaps.append(min(mujoco.mj_geomDistance(m, d, a, b, 0.05, fromto) for a in pads[f] for b in obj))
            if not gaps:
                print(f"{sid:<22}{side:>6}{0:>23}{'-':>12}{'-':>13}{'-':>12}")
                continue
            g = np.array(gaps)
            gaps_all.append(g)
            print(f"{sid:<22}{side:>6}{len(g):>23}{1e3 * np.median(g):>12.1f}{100 * np.mean(np.abs(g) <= 0.001):>12.0f}%"
                  f"{1e3 * max(0.0, -g.min()):>12.1f}")
    be.frame[:] = 0
    if gaps_all:
        g = np.concatenate(gaps_all)
        print(f"all: {len(g)} finger-frames, median pad gap {1e3 * np.median(g):.1f} mm, "
              f"{100 * np.mean(np.abs(g) <= 0.001):.0f}% within 1 mm, {100 * np.mean(g < -0.002):.0f}% deeper than 2 mm")


if __name__ == "__main__":
    main()

"""How close the retargeted reference puts the robot's fingertip pads to the object where the human touches.

    python benchmarks/reference_contact.py [--robot inspire] [--split train] [--stride 3] [--root <dataset>]

For every demo of the split: at every ``--stride``-th frame, the reference qpos (retargeted hand,
demo object pose) is put through MuJoCo kinematics and each fingertip site's signed distance to its
object is read from the object's SDF. Over the frames where the human fingertip is within 5 mm of the
object, prints the median site distance, the pad gap (site distance minus the pad depth,
``retarget.kinematics.PAD_DEPTH``; > 0 means the pad stops short of the surface) and the fraction of
such finger-frames whose pad is within 1 mm of the surface (touching or 1 mm short). A reference that PD
replay can grasp with needs gaps near 0; the retargeting's own ``contact_consistency`` accepts 5 mm.
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np
import torch

from tactiskill import geometry as G
from tactiskill.envs.factory import compose_config, make_env
from tactiskill.envs.inspire import FINGERS
from tactiskill.envs.scene import HAND_PREFIX
from tactiskill.retarget.geometry import object_sdf
from tactiskill.retarget.kinematics import PAD_DEPTH


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robot", default="inspire")
    ap.add_argument("--split", default="train")
    ap.add_argument("--stride", type=int, default=3)
    ap.add_argument("--root", default=None)
    args = ap.parse_args()
    ov = [f"robot={args.robot}", f"dataset.split={args.split}"] + ([f"dataset.root={args.root}"] if args.root else [])
    env = make_env(cfg=compose_config(ov), eval_mode=True, per_demo=True)
    be, m, bank = env.base_env, env.mj_model, env.base_env.bank
    d = mujoco.MjData(m)
    print(f"{'sequence':<22}{'hand':>6}{'contact finger-frames':>23}{'site SDF mm':>13}{'pad gap mm':>12}"
          f"{'pad within 1 mm':>17}")
    gaps_all = []
    for w, sid in enumerate(bank.ids):
        for h, side in enumerate(bank.sides):
            name = bank.obj_names[w][h]
            sdf, cols = object_sdf(bank.obj_mesh[name]), be._obj_q[name]
            tips = [m.site(f"{HAND_PREFIX[side]}{f}_tip").id for f in FINGERS]
            dist, human = [], []
            for t in range(0, int(bank.length[w]), args.stride):
                be.frame[w] = t
                q = be.reference_qpos(torch.tensor([w]))[0]
                d.qpos[:] = q
                mujoco.mj_kinematics(m, d)
                local = G.rotate(G.conj(q[cols[3:]])[None], d.site_xpos[tips] - q[cols[:3]])
                dist.append(sdf.numpy(local))
                human.append(bank.tip_distance[w, t, h].numpy())
            dist, touch = np.array(dist), np.array(human) < 0.005
            if not touch.any():
                print(f"{sid:<22}{side:>6}{0:>23}{'-':>13}{'-':>12}{'-':>17}")
                continue
            gap = dist[touch] - PAD_DEPTH
            gaps_all.append(gap)
            print(f"{sid:<22}{side:>6}{int(touch.sum()):>23}{1e3 * np.median(dist[touch]):>13.1f}"
                  f"{1e3 * np.median(gap):>12.1f}{100 * np.mean(np.abs(gap) <= 0.001):>16.0f}%")
    be.frame[:] = 0
    if gaps_all:
        g = np.concatenate(gaps_all)
        print(f"all: {len(g)} finger-frames, median pad gap {1e3 * np.median(g):.1f} mm, "
              f"{100 * np.mean(np.abs(g) <= 0.001):.0f}% within 1 mm")


if __name__ == "__main__":
    main()

"""How well PD replay of the retargeted reference (zero residual) tracks each demonstration.

    python benchmarks/replay_tracking.py [--robot inspire] [--squeeze 0.0 0.02] [--root <dataset>]
                                         [--override dataset.retarget.pad_squeeze=0.003 ...]

Rolls every demo of the robot's kind from frame 0 with the base command only (no terminations) and
prints the object position error (mean / max, mm), the fingertip error to the reference (mm) and the
mean simulated vs human finger forces (N).
``--squeeze r`` adds a hand-written closed-loop closure on top (a probe of what a residual could do,
not a policy): each finger's flexion offset grows by r (action units) per step while its human force
exceeds 0.3 N and its simulated force is below 0.5 N, and shrinks by r when the human finger is free.
"""

from __future__ import annotations

import tactiskill  # noqa: F401  (first: its CPU-kernel pin must precede numpy and torch, as in a run)

import argparse

import torch

from tactiskill import keys as K
from tactiskill.config import compose_config
from tactiskill.envs.factory import make_env


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robot", default="inspire")
    ap.add_argument("--root", default=None)
    ap.add_argument("--split", default="null")
    ap.add_argument("--squeeze", type=float, nargs="+", default=[0.0])
    ap.add_argument("--override", nargs="*", default=[], help="extra Hydra overrides, e.g. dataset.retarget.pad_squeeze=0.001")
    args = ap.parse_args()
    torch.set_num_threads(1)
    for squeeze in args.squeeze:
        ov = [f"robot={args.robot}", f"dataset.split={args.split}", "env.terminate_on_hand=false",
              "env.terminate_on_object=false", "env.missed_contact=false"]
        if args.root:
            ov.append(f"dataset.root={args.root}")
        ov += args.override
        cfg = compose_config(ov)
        probe = make_env(cfg=cfg, num_envs=1)
        n = probe.base_env.bank.num_demos
        env = make_env(cfg=cfg, num_envs=n, eval_mode=True)
        base = env.base_env
        td = env.reset()
        obj, tip, fs, fh, alive = [], [], [], [], []
        offset = torch.zeros(n, base.num_hands, 5)
        for _ in range(base.bank.max_len - 1):
            action = base.base_action().reshape(n, base.num_hands, 18)
            if squeeze:
                f_sim = td[K.F_SIM].reshape(n, base.num_hands, 5)
                f_hum = base.ref("f_human", 1)
                offset += squeeze * ((f_hum > 0.3) & (f_sim < 0.5)).float() - squeeze * (f_hum < 0.1).float()
                offset.clamp_(0.0, 1.0)
                action[..., :12] += offset[..., base.joint_finger] * base.flex_mask
            td["action"] = action.clamp(-1, 1).reshape(n, -1)
            td = env.step(td)
            nxt = td["next"]
            ctx = base._reward_context(nxt)
            live = base.frame < base.bank.length[base.demo_idx]
            obj.append(torch.linalg.norm(ctx["obj_pos"] - ctx["ref_obj_pos"], dim=-1).max(-1).values)
            tip.append(torch.linalg.norm(ctx["tip_pos"] - ctx["ref_tip_pos"], dim=-1).mean((-1, -2)))
            fs.append(ctx["f_sim"].mean((-1, -2)))
            fh.append(ctx["f_human"].mean((-1, -2)))
            alive.append(live)
            td = env.step_mdp(td)
            td.pop(K.DONE, None)
        m = torch.stack(alive).float()
        ob, tp, s, h = (torch.stack(x) for x in (obj, tip, fs, fh))
        mean = lambda x: (x * m).sum(0) / m.sum(0)
        print(f"replay squeeze={squeeze} ({args.robot}, {n} demos): "
              f"object error mean {1e3 * mean(ob).mean():.1f} mm, max {1e3 * (ob * m).max():.1f} mm; "
              f"fingertip error {1e3 * mean(tp).mean():.1f} mm; "
              f"mean finger force sim {mean(s).mean():.2f} N vs human {mean(h).mean():.2f} N")
        for i, sid in enumerate(base.bank.ids):
            print(f"   {sid:<22} object {1e3 * mean(ob)[i]:6.1f} mm  tips {1e3 * mean(tp)[i]:5.1f} mm  "
                  f"F_sim {mean(s)[i]:.2f} N  F_human {mean(h)[i]:.2f} N")


if __name__ == "__main__":
    main()

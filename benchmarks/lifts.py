"""Does a base without learning lift what the human lifts? One line per lift sequence, then the count.

    python benchmarks/lifts.py [--base replay] [--hands RH LH BiH] [--split null] [overrides ...]
    python benchmarks/lifts.py --trace pick_place_00063 --hands LH [--every 10] [overrides ...]

For every sequence of the split (``null``: all) whose reference object rises at least 3 cm off its start,
the base alone (``base=<kind>``; Hydra-style overrides accepted, e.g. ``env.wrist.kp_rot=100``) is rolled
out from frame 0 with the terminations off. Per sequence: the object, its rise over the lift (the median
over the frames where the reference is at least half its peak rise, so that an object tossed up and dropped
does not count) against the reference's peak rise, the largest deviation from the reference object
position over the lift, and the summed finger forces simulated vs human at the first lift frame. A
sequence counts as lifted when that rise is at least half the reference's peak rise and the physics never
blew up; ``within 3 cm`` also needs the object to stay within 3 cm of the reference over the lift. The last line:
``lifted K/N (within 3 cm: M/N)``.

``--capacity`` adds, per sequence, the share of the reference's lift frames (the object 1 cm above its start
while the human holds it) whose grasp can hold 1.2 times the object's weight
(:mod:`tactiskill.evaluation.capacity`: friction cones, mu = 1, each finger within the real hand's force
limit) for three grasps: ``ref`` the reference posture and wrist (searched offsets applied) at the reference
object pose, ``cmd`` the joint and wrist targets the base commanded, ``sim`` the simulated contacts at the
simulated object pose.

``--trace <sequence>`` rolls out that one sequence the same way and prints, every ``--every`` frames and per
hand, why a lift fails: the reference's and the simulated object's rise, their distance and relative
rotation (degrees), each finger's simulated and human force (N; thumb to pinky), each fingertip's distance
from its reference tip (mm) and the human fingertip's distance from the object surface (mm, negative inside).
"""

from __future__ import annotations

import tactiskill  # noqa: F401  (first: its CPU-kernel pin must precede numpy and torch, as in a run)

import argparse
import logging
import time

import numpy as np
import torch
from torchrl.envs import ExplorationType, set_exploration_type

from tactiskill import keys as K
from tactiskill.config import compose_config
from tactiskill.envs.config import FAILURE_CAUSES
from tactiskill.envs.factory import make_env, split_ids
from tactiskill.evaluation.capacity import GRASPS, RolloutGrasps
from tactiskill.policies.factory import base_only, build_policy

RISE_MIN = 0.03  # m: a sequence is a lift sequence when its reference object rises this much
WITHIN = 0.03  # m
FEASIBLE = 0.9  # --capacity: a grasp is feasible when this share of the lift frames holds 1.2 m g


def lift_sequences(overrides: list[str]) -> list[str]:
    """The sequences of the split whose recorded object rises at least :data:`RISE_MIN` (only these are
    retargeted and rolled out)."""
    ds, ids = split_ids(compose_config(overrides))
    return [sid for sid in ids if any(o.pos[:, 2].max() - o.pos[0, 2] >= RISE_MIN for o in ds[sid].objects.values())]


def lifts(overrides: list[str], trace: str | None = None, every: int = 10, cap: bool = False
          ) -> tuple[int, int, int, dict]:
    """(lifted, within 3 cm, lift sequences, {grasp: sequences whose share is >= FEASIBLE} with ``cap``)."""
    ids = [trace] if trace else lift_sequences(overrides)
    if not ids:
        return 0, 0, 0, {}
    cfg = compose_config(["env.terminate_on_hand=false", "env.terminate_on_object=false", *overrides,
                          f"dataset.sequences=[{','.join(ids)}]"])
    env = make_env(cfg=cfg, eval_mode=True, per_demo=True)
    be = env.base_env
    policy = base_only(build_policy(cfg, env)[0])
    n, h, t_max = be.num_envs, be.num_hands, int(be.bank.length.max()) - 1
    obj, ref, fs, fh = [], [], [], []
    blown = torch.zeros(n, dtype=torch.bool)  # a physics failure (blow-up) in any step
    physics = FAILURE_CAUSES.index("physics")
    td = env.reset()
    z0 = be.ref("obj_pos")[..., 2].clone()
    grasps = RolloutGrasps(be) if cap else None
    if trace:
        print(f"{'frame':>5} {'hand':>4} {'rise ref/sim cm':>15} {'dev cm':>6} {'turn °':>6} | {'F_sim N':^29} | "
              f"{'F_human N':^29} | {'tip - ref tip mm':^29} | {'human tip - surface mm':^29}")
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for f in range(t_max):
            td = env.step(policy(td))
            nxt = td["next"]
            if trace and f % every == 0:
                print_trace(be, nxt, f, z0)
            obj.append(nxt[K.OBJ_POS].reshape(n, h, 3).clone())
            ref.append(be.ref("obj_pos").clone())
            fs.append(nxt[K.F_SIM].reshape(n, h, 5).sum(-1))
            fh.append(be.ref("f_human").sum(-1))
            blown |= nxt[K.FAILURE_CAUSE] == physics
            if grasps is not None:
                grasps.record(z0)
            td = env.step_mdp(td)
    obj, ref, fs, fh = (torch.stack(x, 1).numpy() for x in (obj, ref, fs, fh))  # [n, T, h, ...]
    length = be.bank.length.numpy() - 1
    total = lifted = within = 0
    feasible = {k: 0 for k in GRASPS} if cap else {}
    for w in range(n):
        t = int(length[w])
        for hi in range(h):
            name = be.bank.obj_names[w][hi]
            if hi > 0 and name == be.bank.obj_names[w][0]:
                continue  # one object held by both hands counts once
            rise_ref = ref[w, :t, hi, 2] - ref[w, 0, hi, 2]
            peak_ref = float(rise_ref.max())
            if peak_ref < RISE_MIN:
                continue
            rise = obj[w, :t, hi, 2] - ref[w, 0, hi, 2]
            lift = rise_ref >= 0.5 * peak_ref
            dev = float(np.linalg.norm(obj[w, :t, hi] - ref[w, :t, hi], axis=-1)[lift].max())
            first = int(np.argmax(lift))
            held = float(np.median(rise[lift]))  # the object's rise over the lift: a toss does not count
            ok = held >= 0.5 * peak_ref and not bool(blown[w])
            total, lifted, within = total + 1, lifted + ok, within + (ok and dev <= WITHIN)
            share = ""
            if grasps is not None:
                sh = grasps.shares(w, hi)
                feasible = {k: feasible[k] + (sh[k] >= FEASIBLE) for k in feasible}
                share = "  holds 1.2 m g: " + " ".join(f"{k} {v:4.2f}" for k, v in sh.items())
            print(f"{be.bank.ids[w]:<22} {name:<14} rise {100 * held:5.1f} / {100 * peak_ref:5.1f} cm  "
                  f"max dev {100 * dev:5.1f} cm  sum F sim {fs[w, first, hi]:5.1f} N vs human {fh[w, first, hi]:5.1f} N"
                  f"  {'physics blow-up' if blown[w] else 'lifted' if ok else 'dropped'}"
                  f"{' (within 3 cm)' if ok and dev <= WITHIN else ''}{share}", flush=True)
    env.close()
    return lifted, within, total, feasible


def print_trace(be, nxt, frame: int, z0: torch.Tensor) -> None:
    """One line per hand of world 0 at this frame (see the module's docstring)."""
    h = be.num_hands
    op, rp = nxt[K.OBJ_POS].reshape(-1, h, 3)[0], be.ref("obj_pos")[0]
    oq, rq = nxt[K.OBJ_QUAT].reshape(-1, h, 4)[0], be.ref("obj_quat")[0]
    turn = torch.rad2deg(2 * torch.acos((oq * rq).sum(-1).abs().clamp(max=1.0)))
    tip = (nxt[K.TIP_POS][0] - be.ref("tips")[0]).norm(dim=-1) * 1000
    cols = lambda v: " ".join(f"{x:5.1f}" for x in v.tolist())
    for hi in range(h):
        rise = 100 * (rp[hi, 2] - z0[0, hi]), 100 * (op[hi, 2] - z0[0, hi])
        dev = 100 * (op[hi] - rp[hi]).norm()
        print(f"{frame:>5} {be.sides[hi][0].upper() + 'H':>4} {rise[0]:7.1f} {rise[1]:7.1f} {dev:6.1f} {turn[hi]:6.1f} | "
              f"{cols(nxt[K.F_SIM].reshape(-1, h, 5)[0, hi])} | {cols(be.ref('f_human')[0, hi])} | "
              f"{cols(tip[hi])} | {cols(1000 * be.ref('tip_distance')[0, hi])}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base", default="replay", help="the base to roll out (base=<kind>)")
    ap.add_argument("--hands", nargs="+", default=["RH", "LH", "BiH"], choices=("RH", "LH", "BiH"),
                    help="which sequences: right-hand, left-hand (each with its side's hand), bimanual")
    ap.add_argument("--split", default="null", help="dataset split (null: every sequence)")
    ap.add_argument("--trace", default=None, help="one sequence: a per-frame trace of its rollout instead of the count")
    ap.add_argument("--every", type=int, default=10, help="--trace: frames between lines")
    ap.add_argument("--capacity", action="store_true",
                    help="per sequence, the share of lift frames whose grasp holds 1.2 m g: the reference, the commands, "
                         "the simulated contacts (tactiskill.evaluation.capacity)")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. env.wrist.kp_rot=100")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    logging.getLogger("tactiskill").setLevel(logging.INFO)  # the grasp search's progress lines (ETA)
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    robots = {"RH": ["robot=inspire", "robot.hands=[right]"], "LH": ["robot=inspire", "robot.hands=[left]"],
              "BiH": ["robot=inspire_bimanual"]}
    counts = {}
    for which in args.hands:
        print(f"-- {which}, base={args.base}", flush=True)
        counts[which] = lifts([*robots[which], f"base={args.base}", f"dataset.split={args.split}", *args.overrides],
                              args.trace, args.every, args.capacity)
    for which, (k, m, n, _) in counts.items():
        print(f"{which}: lifted {k}/{n} (within 3 cm: {m}/{n})")
    k, m, n = (sum(c[i] for c in counts.values()) for i in range(3))
    if args.capacity:
        feas = {g: sum(c[3].get(g, 0) for c in counts.values()) for g in GRASPS}
        print(f"holding 1.2 m g in >= {FEASIBLE:.0%} of lift frames: " + ", ".join(f"{g} {v}/{n}" for g, v in feas.items()))
    print(f"lifted {k}/{n} (within 3 cm: {m}/{n})  [{time.perf_counter() - t0:.0f} s]")


if __name__ == "__main__":
    main()

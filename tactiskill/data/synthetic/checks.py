"""The generator's acceptance check: a demonstration whose object is never grasped, is dropped or slips in
the holding hand during the manipulate phase is rejected."""

from __future__ import annotations

import numpy as np

from ...sim import geometry as G
from .sim import DemoSim
from .tasks import TaskPlan

MAX_SLIP = 0.04  # m of object motion in the holding hand's frame before a demo counts as slipped


def make_checker(sim: DemoSim, plan_: TaskPlan):
    """A per-frame checker that rejects drops and slips during the manipulate phase.

    A hand is checked while it holds (finger mode ``hold``) the object it grasps; its reference is
    the object's pose in the hand frame when it started holding, so a handover is judged per hand.
    """
    ref = {}
    state = {"grasp_checked": False}

    def check(t: float, seg):
        phase = seg.phase
        if phase == "manipulate" and not state["grasp_checked"]:
            state["grasp_checked"] = True
            for side in plan_.grasping:
                if seg.fingers.get(side, "hold") != "hold":
                    continue
                touching = int(np.sum(sim.finger_force(side) > 0.2))
                palm = float(sim.taxel_force(side)[60:132].sum())
                if touching < 2 and palm < 0.5:
                    return "never_grasped"
        if phase != "manipulate":
            return None
        for side, name in plan_.grasping.items():
            if seg.fingers.get(side, "hold") != "hold":
                ref.pop(side, None)
                continue
            wp, wq = sim.wrist_pose(side)
            op, _ = sim.obj_pose(name)
            local = G.rotate(G.conj(wq), op - wp)
            if side not in ref:
                ref[side] = local
            elif np.linalg.norm(local - ref[side]) > MAX_SLIP:
                return "slipped" if op[2] > 0.01 else "dropped"
        return None

    return check

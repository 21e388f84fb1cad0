"""Physics for the synthetic demonstrations: human hand(s) + glove + objects on a table.

The hands are floating, gravity-compensated, and driven by the same bounded wrist servo as the robot
(:func:`tactiskill.sim.scene.attach_floating_hand`); fingers are position servos. Objects move only
through contact. Physics runs at 480 Hz; one recorded mocap frame every 4 steps (120 Hz).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from ...sim.objects import ObjectSpec
from ...sim.scene import WristServo, add_object, attach_floating_hand, make_world
from .. import layout as L
from .hand import human_hand_spec
from .objects import CatalogObject

PREFIX = {"right": "rh_", "left": "lh_"}
FRAME_SUBSTEPS = 4  # 480 Hz physics, 120 Hz frames
HUMAN_WRIST = WristServo(kp_pos=3000.0, kv_pos=60.0, force_limit=60.0, kp_rot=20.0, kv_rot=0.6, torque_limit=4.0,
                         armature=0.0)

# per digit (thumb, index, middle, ring, pinky): joint names and open/closed synergy postures
DIGIT_JOINTS = {
    "thumb": ("thumb_metacarpal_j0", "thumb_metacarpal_j1", "thumb_proximal_j0", "thumb_distal_j0"),
    **{f: (f"{f}_proximal_j0", f"{f}_proximal_j1", f"{f}_middle_j0", f"{f}_distal_j0")
       for f in ("index", "middle", "ring", "pinky")},
}
OPEN = {"thumb": (-0.2, -0.1, 0.0, 0.0), "finger": (0.0, 0.05, 0.05, 0.05)}
CLOSED = {"thumb": (0.3, 0.9, 0.9, 1.0), "finger": (0.0, 1.6, 1.9, 1.3)}


@dataclass
class Recording:
    """What the mocap and the glove would see, at 120 Hz (forces are the simulated truth)."""

    time: list = field(default_factory=list)
    keypoints: dict = field(default_factory=dict)  # side -> list of [21, 3]
    wrist_pos: dict = field(default_factory=dict)
    wrist_quat: dict = field(default_factory=dict)
    taxel_force: dict = field(default_factory=dict)  # side -> list of [162]
    flex: dict = field(default_factory=dict)  # side -> list of [5] mean flexion (bend sensors)
    obj_pos: dict = field(default_factory=dict)
    obj_quat: dict = field(default_factory=dict)


class DemoSim:
    def __init__(self, sides, objects: list[tuple[CatalogObject, tuple, tuple]], scale: float,
                 hand_init: dict[str, tuple]):
        spec = make_world("synthetic", 1.0 / (120.0 * FRAME_SUBSTEPS))
        for side in sides:
            pos, quat = hand_init[side]
            attach_floating_hand(spec, human_hand_spec(side, scale), PREFIX[side], pos, quat, HUMAN_WRIST)
        for obj, pos, quat in objects:
            add_object(spec, ObjectSpec(obj.name, obj.mesh(), mass=obj.mass, pos=pos, quat=quat, friction=obj.friction))
        self.model = m = spec.compile()
        self.data = mujoco.MjData(m)
        self.sides = tuple(sides)
        self.objects = [o.name for o, _, _ in objects]
        self.ids = {}
        for side in sides:
            p = PREFIX[side]
            acts = {m.actuator(i).name: i for i in range(m.nu)}
            self.ids[side] = {
                "act": [[acts[f"{p}{j}_act"] for j in DIGIT_JOINTS[d]] for d in L.FINGERS],
                "qadr": [[m.joint(f"{p}{j}").qposadr[0] for j in DIGIT_JOINTS[d]] for d in L.FINGERS],
                "taxel_adr": np.array([m.sensor(f"{p}taxel_{c}").adr[0] for c in L.PRESSURE]),
                "kp": np.array([m.site(f"{p}kp_{k}").id for k in range(21)]),
                "base": m.body(f"{p}base").id,
                "mocap": m.body(f"{p}wrist_target").mocapid[0],
            }
        self.obj_body = {n: m.body(n).id for n in self.objects}
        self.closure = {s: np.zeros(5) for s in sides}
        self.rec = Recording()
        mujoco.mj_forward(m, self.data)

    # -- control -----------------------------------------------------------------------------
    def set_wrist(self, side: str, pos, quat) -> None:
        mid = self.ids[side]["mocap"]
        self.data.mocap_pos[mid] = pos
        self.data.mocap_quat[mid] = quat

    def set_closure(self, side: str, closure: np.ndarray) -> None:
        self.closure[side] = np.clip(closure, 0.0, 1.0)
        for i, d in enumerate(L.FINGERS):
            key = "thumb" if d == "thumb" else "finger"
            q = np.array(OPEN[key]) + self.closure[side][i] * (np.array(CLOSED[key]) - np.array(OPEN[key]))
            self.data.ctrl[self.ids[side]["act"][i]] = q

    def step_frame(self) -> None:
        mujoco.mj_step(self.model, self.data, nstep=FRAME_SUBSTEPS)
        w = self.data.warning
        if w[mujoco.mjtWarning.mjWARN_BADQACC].number or w[mujoco.mjtWarning.mjWARN_BADQVEL].number:
            raise FloatingPointError("physics blow-up in the synthetic demo")

    # -- sensing -----------------------------------------------------------------------------
    def taxel_force(self, side: str) -> np.ndarray:
        out = np.zeros(L.NUM_CELLS)
        out[L.PRESSURE] = self.data.sensordata[self.ids[side]["taxel_adr"]]
        return out

    def finger_force(self, side: str) -> np.ndarray:
        tf = self.taxel_force(side)
        return np.array([tf[L.finger_taxels(f)].sum() for f in L.FINGERS])

    def obj_pose(self, name: str):
        b = self.obj_body[name]
        return self.data.xpos[b].copy(), self.data.xquat[b].copy()

    def wrist_pose(self, side: str):
        b = self.ids[side]["base"]
        return self.data.xpos[b].copy(), self.data.xquat[b].copy()

    def record(self, t: float) -> None:
        r, d = self.rec, self.data
        r.time.append(t)
        for side in self.sides:
            ids = self.ids[side]
            r.keypoints.setdefault(side, []).append(d.site_xpos[ids["kp"]].copy())
            p, q = self.wrist_pose(side)
            r.wrist_pos.setdefault(side, []).append(p)
            r.wrist_quat.setdefault(side, []).append(q)
            r.taxel_force.setdefault(side, []).append(self.taxel_force(side))
            flex = [np.mean(d.qpos[a[1:]]) for a in ids["qadr"]]
            r.flex.setdefault(side, []).append(np.array(flex))
        for n in self.objects:
            p, q = self.obj_pose(n)
            r.obj_pos.setdefault(n, []).append(p)
            r.obj_quat.setdefault(n, []).append(q)

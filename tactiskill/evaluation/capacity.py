"""Grasp-wrench capacity of what a rollout does: the reference, the commands and the simulated contacts.

The retargeting's report (:func:`~tactiskill.retarget.grasp.feasibility`) scores the reference posture at
its own geometry (the pads within 1 mm of the surface). What a base sends differs from it: the commanded
depth (``q_cmd``) and the force loop flex the fingers past the surface, and the searched offsets move the
wrist. This module scores the same friction-cone programme (:func:`~tactiskill.retarget.grasp.capacity`:
mu = 1, each finger's normal forces within the real hand's limit, the palm's within its own) on three
grasps per lift frame, so that a reader can see which of them predicts what the physics holds:

- ``ref``: the bank's reference posture ``q`` and wrist (the searched offsets applied), at the reference
  object pose, contacts within 1 mm (the retargeting report's grasp, after the search);
- ``cmd``: the joint targets and wrist target the base commanded at that frame, at the reference object
  pose (a target inside the object is where the servo squeezes);
- ``sim``: the simulated contacts themselves (MuJoCo's contact points and normals between the hand's bodies
  and the object, penetration or gap within 1 mm), at the simulated object pose.

A frame counts when its capacity reaches :data:`~tactiskill.retarget.grasp.FACTOR` times the object's
weight. :class:`RolloutGrasps` records the three over a rollout's lift frames (the reference object at
least 1 cm above its start while a hand holds it in the human data; ``benchmarks/lifts.py --capacity``).
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch

from ..retarget.geometry import object_sdf
from ..retarget.grasp import FACTOR, WITHIN, Contacts, capacity, hands_capacity, held_share, limit_group
from ..retarget.kinematics import hand_kinematics
from ..sim.inspire import joint_names
from ..sim.scene import HAND_PREFIX

GRASPS = ("ref", "cmd", "sim")


def hand_body_groups(model: mujoco.MjModel, prefixes: list[str]) -> dict[int, str]:
    """{body id: "<hand index>:<limit group>"} for every body of each hand (bodies named ``<prefix><link>``;
    the mocap wrist target is no part of the hand)."""
    out = {}
    for b in range(model.nbody):
        name = model.body(b).name
        for k, p in enumerate(prefixes):
            if name.startswith(p) and not name.endswith("wrist_target"):
                out[b] = f"{k}:{limit_group(name[len(p):])}"
    return out


def sim_contacts(model: mujoco.MjModel, data: mujoco.MjData, obj_body: int, groups: dict[int, str],
                 within: float = WITHIN) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """The hand-object contacts of ``data`` whose distance is below ``within`` (negative: penetration):
    points [C, 3], the inward normals at the object (the direction the hand pushes it) [C, 3] and their
    limit groups (from :func:`hand_body_groups`); contacts with anything else (the table) are left out."""
    pts, nrm, grp = [], [], []
    for i in range(data.ncon):
        c = data.contact[i]
        b1, b2 = int(model.geom_bodyid[c.geom1]), int(model.geom_bodyid[c.geom2])
        if obj_body not in (b1, b2) or c.dist > within:
            continue
        other = b2 if b1 == obj_body else b1
        if other not in groups:
            continue
        n = np.asarray(c.frame[:3], dtype=np.float64)  # MuJoCo: the normal points from geom1 to geom2
        pts.append(np.array(c.pos, dtype=np.float64))
        nrm.append(n if b2 == obj_body else -n)
        grp.append(groups[other])
    if not pts:
        return np.zeros((0, 3)), np.zeros((0, 3)), []
    return np.stack(pts), np.stack(nrm), grp


class CapacityProbe:
    """The static grasps (``ref``, ``cmd``) of one object held by some hands, scored per frame."""

    def __init__(self, sides: list[str], mesh_path: str, com_local: np.ndarray):
        import trimesh

        mesh = trimesh.load(mesh_path, force="mesh")
        sdf = object_sdf(mesh_path)
        self.contacts = [Contacts(hand_kinematics(s, "full"), mesh, sdf) for s in sides]
        order = joint_names()
        self.perm = [[order.index(j) for j in c.kin.joint_names] for c in self.contacts]  # env order -> chain order
        self.com_local = np.asarray(com_local, dtype=np.float64)

    def capacity(self, q, wrist_pos, wrist_quat, obj_pos, obj_quat) -> np.ndarray:
        """[T] capacity (N) of the grasp with joints ``q`` [T, H, 12] (the env's joint order) and wrists
        [T, H, 3] / [T, H, 4] (H: this probe's hands, in its order) on the object at [T, 3] / [T, 4]."""
        hands = [(c, q[:, k][:, self.perm[k]], wrist_pos[:, k], wrist_quat[:, k]) for k, c in enumerate(self.contacts)]
        return hands_capacity(hands, np.arange(len(obj_pos)), obj_pos, obj_quat, self.com_local)


def shares(caps: dict[str, np.ndarray], mass: float, factor: float = FACTOR) -> dict[str, float]:
    """Per grasp, the share of frames whose capacity holds ``factor`` times the weight of ``mass`` (kg)."""
    return {k: held_share(v, mass, factor) if len(v) else float("nan") for k, v in caps.items()}


class RolloutGrasps:
    """The three grasps of a rollout of a :class:`~tactiskill.envs.tracking_env.HandObjectTrackingEnv`: call
    :meth:`record` after every step; :meth:`shares` then scores each world's object over the frames recorded."""

    def __init__(self, be):
        self.be, m = be, be.mj_model
        self.groups = hand_body_groups(m, [HAND_PREFIX[s] for s in be.sides])
        self.rows = {}  # (world, hand) -> lists of per-frame fields
        self.probes = {}  # (object, hand sides) -> CapacityProbe (its mesh and SDF loaded once)
        names = be.bank.obj_names
        self.same = torch.tensor([[[a == b for b in row] for a in row] for row in names])  # [n, h, h]: one object

    def record(self, z0: torch.Tensor) -> None:
        """After a step, for each world's object 1 cm above its start height ``z0`` [n, h] (the reference's) while a
        hand touches it in the human data (a lid set down on a pot is above its start, but no hand holds it):
        the reference, the commands and the simulated contacts' capacity."""
        be, t, ix = self.be, self.be.backend.t, self.be._ix
        frame = torch.minimum(be.frame, be.bank.length[be.demo_idx] - 1)
        touching = be.bank.contact[be.demo_idx, frame].any(-1)  # [n, h]: the human's fingers on the object
        held = (self.same & touching[:, None, :]).any(-1)
        lifted = ((be.ref("obj_pos")[..., 2] - z0 >= 0.01) & held).numpy()  # [n, h]
        if not lifted.any():
            return
        fields = {"q": be.ref("q"), "wrist_pos": be.ref("wrist_pos"), "wrist_quat": be.ref("wrist_quat"),
                  "cmd_q": t.ctrl[:, ix.finger_act], "cmd_pos": t.mocap_pos[:, ix.mocap], "cmd_quat": t.mocap_quat[:, ix.mocap],
                  "obj_pos": be.ref("obj_pos"), "obj_quat": be.ref("obj_quat")}
        fields = {k: v.double().numpy() for k, v in fields.items()}
        for w in np.flatnonzero(lifted.any(1)):
            d = be.backend.data(int(w))
            for hi in np.flatnonzero(lifted[w]):
                body = int(be._w_obj_body[w, hi])
                pts, nrm, grp = sim_contacts(be.mj_model, d, body, self.groups)
                row = self.rows.setdefault((int(w), int(hi)), {k: [] for k in (*fields, "sim")})
                for k, v in fields.items():
                    row[k].append(v[w])
                row["sim"].append(capacity(pts, nrm, grp, d.xipos[body]))

    def shares(self, w: int, hi: int) -> dict[str, float]:
        """{grasp: share of the recorded frames of world ``w``'s object of hand ``hi`` holding 1.2 m g} (NaN
        where none was recorded)."""
        be, row = self.be, self.rows.get((w, hi))
        if row is None:
            return {k: float("nan") for k in GRASPS}
        name = be.bank.obj_names[w][hi]
        hands = [k for k in range(be.num_hands) if be.bank.obj_names[w][k] == name]
        body = int(be._w_obj_body[w, hi])
        sides = tuple(be.sides[k] for k in hands)
        if (name, sides) not in self.probes:
            self.probes[name, sides] = CapacityProbe(list(sides), be.bank.obj_mesh[name], be.mj_model.body_ipos[body])
        probe = self.probes[name, sides]
        a = {k: np.stack(v)[:, hands] if k not in ("obj_pos", "obj_quat", "sim") else np.asarray(v) for k, v in row.items()}
        obj_pos, obj_quat = a["obj_pos"][:, hi], a["obj_quat"][:, hi]
        caps = {"ref": probe.capacity(a["q"], a["wrist_pos"], a["wrist_quat"], obj_pos, obj_quat),
                "cmd": probe.capacity(a["cmd_q"], a["cmd_pos"], a["cmd_quat"], obj_pos, obj_quat),
                "sim": a["sim"]}
        return shares(caps, float(be.mj_model.body_mass[body]))

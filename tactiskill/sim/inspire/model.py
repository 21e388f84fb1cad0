"""The Inspire hand authored as an ``mujoco.MjSpec`` from :mod:`.tables`.

Physics choices (paper appendix, "Hyperparameters"): 60 Hz control with 2 substeps (timestep 1/120 s),
friction 1.0 on the fingers, joint damping 0.5. PD gains: MuJoCo position servos with
``kp = 10 N·m/rad`` on the fingers (torque bounded at ±1.0 N·m, about 13 N at a fingertip, the
order of the real hand's ~7-13 N) and joint armature 0.002 kg·m² standing in for the reflected
inertia of the real linear drives. With damping 0.5 the servo is over-damped (ζ ≈ 1.8) and settles
a 0.5 rad step in about 0.25 s; without the armature a 1/120 s step cannot hold gram-scale links.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from . import tables as T

HAND_CONTYPE = 2
HAND_CONAFFINITY = 1
"""Hand geoms collide with the world (contype 1) but not with themselves or the other hand."""


@dataclass(frozen=True)
class HandPhysics:
    timestep: float = 1.0 / 120.0
    joint_damping: float = 0.5
    armature: float = 0.002
    kp: float = 10.0
    force_limit: float = 1.0
    thumb_force_limit: float = 1.5
    friction: tuple[float, float, float] = (1.0, 0.005, 0.0001)
    condim: int = 4


def rpy_to_quat(rpy) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw to a wxyz quaternion (R = Rz·Ry·Rx)."""
    r, p, y = (0.5 * v for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ])


def _mirror_axis(side: str, link: str) -> int | None:
    if side == "right":
        return None
    return T.MIRROR_AXIS_LEFT.get(link, 1)


def _mirror_box(b: T.Box, ax: int | None) -> T.Box:
    if ax is None:
        return b
    lo, hi = list(b.lo), list(b.hi)
    lo[ax], hi[ax] = -b.hi[ax], -b.lo[ax]
    return T.Box(tuple(lo), tuple(hi))


def _mirror_capsule(c: T.Capsule, ax: int | None) -> T.Capsule:
    if ax is None:
        return c
    a, b = list(c.a), list(c.b)
    a[ax], b[ax] = -a[ax], -b[ax]
    return T.Capsule(tuple(a), tuple(b), c.radius)


def _mirror_inertial(inr: T.Inertial, ax: int | None) -> T.Inertial:
    if ax is None:
        return inr
    com = list(inr.com)
    com[ax] = -com[ax]
    ixx, iyy, izz, ixy, ixz, iyz = inr.full
    flip = {0: (-1, -1, 1), 1: (-1, 1, -1), 2: (1, -1, -1)}[ax]  # signs of ixy, ixz, iyz
    return T.Inertial(inr.mass, tuple(com), (ixx, iyy, izz, flip[0] * ixy, flip[1] * ixz, flip[2] * iyz))


def _capsule_frame(c: T.Capsule):
    a, b = np.asarray(c.a), np.asarray(c.b)
    d = b - a
    half = 0.5 * float(np.linalg.norm(d))
    z = d / (2 * half)
    # quaternion rotating +z onto d
    v = np.cross([0.0, 0.0, 1.0], z)
    w = 1.0 + z[2]
    q = np.array([w, *v]) if w > 1e-9 else np.array([0.0, 1.0, 0.0, 0.0])
    return 0.5 * (a + b), q / np.linalg.norm(q), half


def _add_shape(body, shape, *, site: bool, name: str, grow: float = 0.0, **attrs):
    el = body.add_site(name=name) if site else body.add_geom(name=name)
    if isinstance(shape, T.Box):
        lo, hi = np.asarray(shape.lo), np.asarray(shape.hi)
        el.type = mujoco.mjtGeom.mjGEOM_BOX
        el.pos = 0.5 * (lo + hi)
        el.size = 0.5 * (hi - lo) + grow
    else:
        pos, quat, half = _capsule_frame(shape)
        el.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        el.pos, el.quat = pos, quat
        el.size = [shape.radius + grow, half, 0.0]
    for k, v in attrs.items():
        setattr(el, k, v)
    return el


def _style_geom(g, phys: HandPhysics, rgba):
    g.contype, g.conaffinity = HAND_CONTYPE, HAND_CONAFFINITY
    g.condim = phys.condim
    g.friction = list(phys.friction)
    g.rgba = rgba


def _set_inertial(body, inr: T.Inertial):
    body.explicitinertial = True
    body.mass = inr.mass
    body.ipos = list(inr.com)
    body.fullinertia = list(inr.full)


_SKIN = [0.82, 0.82, 0.85, 1.0]
_DARK = [0.25, 0.27, 0.3, 1.0]


def hand_spec(side: str, actuation: str = "independent", physics: HandPhysics | None = None) -> mujoco.MjSpec:
    """A standalone, fixed-base Inspire hand.

    The world frame coincides with the URDF ``base`` frame (fingers along +z, palm normal +x).
    Joints carry the fact sheet's names and limits; sites ``<finger>_tip`` sit at the tip frames;
    every pad in :data:`tables.PADS` has a site ``pad_<pad>`` and a touch sensor ``touch_<pad>``.

    ``actuation="independent"``: 12 position servos ``act_<joint>`` (the simulated 12-DoF hand).
    ``actuation="coupled"``: 6 servos ``act_<dof>`` in the real order (pinky, ring, middle, index,
    thumb_bend, thumb_rotation) and the mimic couplings as joint equalities.
    """
    if side not in ("right", "left"):
        raise ValueError(f"hand_spec: side must be 'right' or 'left', got {side!r}")
    if actuation not in ("independent", "coupled"):
        raise ValueError(f"hand_spec: actuation must be 'independent' or 'coupled', got {actuation!r}")
    phys = physics or HandPhysics()
    spec = mujoco.MjSpec()
    spec.modelname = f"inspire_{side}"
    spec.compiler.degree = False
    spec.option.timestep = phys.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0

    base = spec.worldbody.add_body(name="base")
    palm = base.add_body(name="hand_base_link", quat=rpy_to_quat(T.BASE_RPY[side]))
    bodies = {"hand_base_link": palm}
    _set_inertial(palm, _mirror_inertial(T.INERTIALS_RIGHT["hand_base_link"], _mirror_axis(side, "hand_base_link")))

    ax = _mirror_axis(side, "hand_base_link")
    for i, box in enumerate(T.PALM_BOXES_RIGHT):
        g = _add_shape(palm, _mirror_box(box, ax), site=False, name=f"palm_col{i}")
        _style_geom(g, phys, _SKIN if i < 3 else _DARK)
    r, half, y = T.WRIST_FLANGE
    g = palm.add_geom(name="wrist_flange", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r, half, 0],
                      pos=[0, y, 0], quat=rpy_to_quat((math.pi / 2, 0, 0)))
    _style_geom(g, phys, _DARK)

    for row in T.joint_rows(side):
        parent = bodies[row.parent]
        body = parent.add_body(name=row.child, pos=list(row.xyz), quat=rpy_to_quat(row.rpy))
        bodies[row.child] = body
        lax = _mirror_axis(side, row.child)
        _set_inertial(body, _mirror_inertial(T.INERTIALS_RIGHT[row.child], lax))
        body.add_joint(
            name=row.name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(row.axis),
            range=[row.lower, row.upper], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            damping=phys.joint_damping, armature=phys.armature,
        )
        for k, shape in enumerate(T.LINK_COLLISION_RIGHT[row.child]):
            shape = _mirror_box(shape, lax) if isinstance(shape, T.Box) else _mirror_capsule(shape, lax)
            g = _add_shape(body, shape, site=False, name=f"{row.child}_col{k}")
            _style_geom(g, phys, _SKIN if "intermediate" in row.child or "distal" in row.child else _DARK)

    for finger, off in T.tip_offsets(side).items():
        bodies[T.TIP_PARENT[finger]].add_site(
            name=f"{finger}_tip", pos=list(off), size=[0.002, 0, 0], rgba=[1, 0.2, 0.2, 1], group=3
        )
    _add_pads(spec, bodies, side)
    _add_actuators(spec, actuation, phys)
    return spec


def _pad_shape(pad: str):
    finger, part = pad.split("_", 1) if pad != "palm" else ("palm", "palm")
    if pad == "palm":
        return T.PALM_PAD_RIGHT
    if finger == "thumb":
        link = T.PAD_LINK[pad]
        return T.LINK_COLLISION_RIGHT[link][0]
    if part == "tip":
        return T.TIP_PADS_RIGHT[finger]
    return T.MIDDLE_PAD_RIGHT if part == "middle" else T.PROXIMAL_PAD_RIGHT


def _add_pads(spec: mujoco.MjSpec, bodies, side: str):
    for pad in T.PADS:
        link = T.PAD_LINK[pad]
        ax = _mirror_axis(side, link)
        shape = _pad_shape(pad)
        grow = 0.0025 if isinstance(shape, T.Capsule) else 0.0
        shape = _mirror_box(shape, ax) if isinstance(shape, T.Box) else _mirror_capsule(shape, ax)
        _add_shape(bodies[link], shape, site=True, name=f"pad_{pad}", grow=grow,
                   rgba=[0.2, 0.5, 1.0, 0.25], group=4)
        spec.add_sensor(name=f"touch_{pad}", type=mujoco.mjtSensor.mjSENS_TOUCH,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"pad_{pad}")


def joint_names(side: str | None = None) -> list[str]:
    """The 12 joint names in model order (thumb chain first, then index..pinky)."""
    return [r.name for r in T.joint_rows(side or "right")]


def _add_actuators(spec: mujoco.MjSpec, actuation: str, phys: HandPhysics):
    rows = {r.name: r for r in T.joint_rows("right")}
    if actuation == "independent":
        targets = [(f"act_{n}", n) for n in rows]
    else:
        targets = [(f"act_{dof}", j) for dof, j in zip(T.ACTUATOR_ORDER, T.ACTUATED_JOINTS)]
        for r in rows.values():
            if r.mimic_of:
                spec.add_equality(
                    name=f"couple_{r.name}", type=mujoco.mjtEq.mjEQ_JOINT, name1=r.name, name2=r.mimic_of,
                    data=[r.mimic_offset, r.mimic_mult] + [0.0] * 10,
                )
    for name, joint in targets:
        r = rows[joint]
        lim = phys.thumb_force_limit if joint.startswith("thumb") else phys.force_limit
        act = spec.add_actuator(name=name, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=phys.kp, kv=0.0)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [r.lower, r.upper]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-lim, lim]

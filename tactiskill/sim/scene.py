"""Scene builder: table, one or two floating Inspire hands, and mesh objects, as one ``MjSpec``.

Each hand hangs from a free joint on its ``base`` body and is gravity-compensated (the kinematic
baseline's gravity-free floating hand). It is driven toward a target 6D pose by six bounded
Cartesian position servos (``<prefix>wrist_{x,y,z,rx,ry,rz}``, site transmission with a ``refsite``
on a mocap body ``<prefix>wrist_target``): the target pose is the wrist command; the forces are
bounded, so holding an object must be earned through contact. Names carry a per-hand prefix,
``rh_`` or ``lh_``, in single-hand scenes too.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from .inspire import hand_spec
from .inspire.model import HandPhysics
from .objects import ObjectSpec, prepare

WORLD_CONTYPE = 1
WORLD_CONAFFINITY = 3  # collides with world (1) and hands (2)

HAND_PREFIX = {"right": "rh_", "left": "lh_"}


@dataclass(frozen=True)
class WristServo:
    """Bounded Cartesian PD on the floating wrist (translation N/m, N·s/m, N; rotation per rad).

    Tuned for the 1/120 s step: tracking a 0.2 m/s sinusoid lags ~2.5 mm (4 mm peak); doubling
    ``kp_pos`` goes unstable at this step size. The rotation is 100x stiffer than one finger joint
    (1000 N·m/rad: a hand that squeezes does not turn away from the object), which is stable only with
    the reflected inertia of an arm on the free joint (``armature``); without it, rollouts at 1000 blow up.
    """

    kp_pos: float = 2000.0
    kv_pos: float = 40.0
    force_limit: float = 40.0
    kp_rot: float = 1000.0
    kv_rot: float = 20.0
    torque_limit: float = 3.0
    armature: float = 0.1  # kg and kg·m² on the free joint's dofs: the reflected inertia of an arm holding the hand


@dataclass
class SceneConfig:
    hands: Sequence[str] = ("right",)
    actuation: str = "independent"
    objects: Sequence[ObjectSpec] = ()
    table: bool = True
    table_size: tuple[float, float, float] = (0.5, 0.8, 0.015)  # half extents; top face at z = 0
    table_friction: float = 1.0
    wrist: WristServo = field(default_factory=WristServo)
    hand_physics: HandPhysics = field(default_factory=HandPhysics)
    hand_init: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = field(default_factory=dict)
    gravity: float = 9.81


def _default_hand_pose(side: str) -> tuple[list[float], list[float]]:
    y = -0.15 if side == "right" else 0.15
    return [0.0, y, 0.25], [1.0, 0.0, 0.0, 0.0]


def build_scene(cfg: SceneConfig) -> mujoco.MjSpec:
    """Compose the scene spec; call ``.compile()`` on the result for an ``MjModel``."""
    hands = tuple(cfg.hands)
    if not hands or len(set(hands)) != len(hands) or not set(hands) <= {"right", "left"}:
        raise ValueError(f"scene: hands must be a non-empty subset of ('right', 'left'), got {hands}")
    spec = make_world("tactiskill_" + "_".join(hands), cfg.hand_physics.timestep, cfg.gravity,
                      cfg.table_size if cfg.table else None, cfg.table_friction)
    for side in hands:
        _add_hand(spec, side, cfg)
    for obj in cfg.objects:
        add_object(spec, obj)
    return spec


def make_world(name: str, timestep: float, gravity: float = 9.81, table_size=(0.5, 0.8, 0.015),
               table_friction: float = 1.0) -> mujoco.MjSpec:
    """An empty world with the project's solver options, lights, and a table (top face at z = 0)."""
    spec = mujoco.MjSpec()
    spec.modelname = name
    spec.compiler.degree = False
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    spec.option.gravity = [0.0, 0.0, -gravity]
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 720
    spec.stat.center = [0.0, 0.0, 0.1]
    spec.stat.extent = 0.6
    wb = spec.worldbody
    wb.add_light(name="key", pos=[0.4, -0.4, 1.2], dir=[-0.3, 0.3, -1.0], diffuse=[0.8, 0.8, 0.8])
    wb.add_light(name="fill", pos=[-0.5, 0.5, 1.0], dir=[0.4, -0.4, -1.0], diffuse=[0.3, 0.3, 0.3])
    if table_size is not None:
        hx, hy, hz = table_size
        wb.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=[hx, hy, hz], pos=[0, 0, -hz],
                    rgba=[0.55, 0.45, 0.35, 1.0], friction=[table_friction, 0.005, 0.0001],
                    contype=WORLD_CONTYPE, conaffinity=WORLD_CONAFFINITY)
    return spec


def _add_hand(spec: mujoco.MjSpec, side: str, cfg: SceneConfig) -> None:
    pos, quat = cfg.hand_init.get(side, _default_hand_pose(side))
    attach_floating_hand(spec, hand_spec(side, cfg.actuation, cfg.hand_physics), HAND_PREFIX[side], pos, quat,
                         cfg.wrist)


def attach_floating_hand(spec: mujoco.MjSpec, child: mujoco.MjSpec, prefix: str, pos, quat,
                         w: WristServo) -> None:
    """Attach ``child``'s ``base`` body under a free joint with the bounded wrist servo."""
    frame = spec.worldbody.add_frame(pos=list(pos), quat=list(quat))
    base = frame.attach_body(child.body("base"), prefix, "")
    free = base.add_freejoint(name=f"{prefix}wrist_free")
    free.armature = w.armature
    base.add_site(name=f"{prefix}wrist", pos=[0, 0, 0], size=[0.005, 0, 0], group=3)
    _gravcomp(base)

    target = spec.worldbody.add_body(name=f"{prefix}wrist_target", mocap=True, pos=list(pos), quat=list(quat))
    target.add_site(name=f"{prefix}wrist_target", size=[0.006, 0, 0], rgba=[0.2, 0.9, 0.2, 0.5], group=3)
    for k, axis in enumerate(("x", "y", "z", "rx", "ry", "rz")):
        gear = [0.0] * 6
        gear[k] = 1.0
        rot = k >= 3
        act = spec.add_actuator(name=f"{prefix}wrist_{axis}", target=f"{prefix}wrist",
                                trntype=mujoco.mjtTrn.mjTRN_SITE, refsite=f"{prefix}wrist_target")
        act.gear = gear
        act.set_to_position(kp=w.kp_rot if rot else w.kp_pos, kv=w.kv_rot if rot else w.kv_pos)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-0.5, 0.5]
        lim = w.torque_limit if rot else w.force_limit
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-lim, lim]


def _gravcomp(body) -> None:
    body.gravcomp = 1.0
    child = body.first_body()
    while child is not None:
        _gravcomp(child)
        child = body.next_body(child)


def add_object(spec: mujoco.MjSpec, obj: ObjectSpec):
    """Add a (free) rigid object from a mesh; returns its body."""
    prep = prepare(obj)
    name = obj.name
    parent = spec.worldbody
    body = parent.add_body(name=name, pos=list(obj.pos), quat=list(obj.quat))
    if obj.free:
        body.add_freejoint(name=f"{name}_free")
    body.explicitinertial = True
    body.mass = prep.mass
    body.ipos = prep.com.tolist()
    i = prep.inertia
    body.fullinertia = [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]
    for k, (v, f) in enumerate(prep.hulls):
        mname = f"{name}_hull{k}"
        m = spec.add_mesh(name=mname, uservert=np.asarray(v, np.float32).ravel().tolist(),
                          userface=np.asarray(f, np.int32).ravel().tolist())
        m.maxhullvert = obj.max_hull_vertices
        body.add_geom(name=f"{name}_col{k}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mname,
                      contype=WORLD_CONTYPE, conaffinity=WORLD_CONAFFINITY, group=3,
                      friction=[obj.friction, 0.005, 0.0001], rgba=[0.3, 0.6, 0.9, 0.4])
    spec.add_mesh(name=f"{name}_visual", uservert=np.asarray(prep.mesh.vertices, np.float32).ravel().tolist(),
                  userface=np.asarray(prep.mesh.faces, np.int32).ravel().tolist())
    body.add_geom(name=f"{name}_visual", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{name}_visual",
                  contype=0, conaffinity=0, group=1, rgba=list(obj.rgba), mass=0.0)
    body.add_site(name=f"{name}_com", pos=prep.com.tolist(), size=[0.004, 0, 0], group=3)
    return body


def hand_sides(model: mujoco.MjModel) -> list[str]:
    """The hands present in a compiled scene, in ('right', 'left') order."""
    return [s for s, p in HAND_PREFIX.items() if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, p + "base") >= 0]

"""A human-proportioned hand for the synthetic dataset, wearing the 162-cell glove.

Frame (both sides): +z along the fingers, +x out of the palm (palm normal), thumb toward +y on the
right hand and -y on the left (the left hand is the exact mirror image). 20 hinge DoF: per finger MCP
abduction and flexion, PIP and DIP flexion; thumb CMC opposition and flexion, MCP and IP flexion.
Segment lengths are adult-male MANO-like proportions (index 39/22/18 mm ...), multiplied by the
subject's ``scale``. Bodies carry no rotation at the zero pose, so mirroring is a reflection of
positions and axes.

Every pressure cell of :mod:`tactiskill.data.layout` is a touch site on the palmar side of its
segment: a fingertip has 2 rows x 3 columns, the middle and proximal phalanges 1 x 3, the palm
12 + 15 + 15 + 15 + 15. Touch sensors ``taxel_<i>`` read the summed normal force in each.
The 21 keypoints are sites ``kp_<i>`` (MANO order); fingertip keypoints sit on the distal pad.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .. import layout as L

FINGER_GEOM = {  # segment lengths (m) and radii at scale 1
    "index": ((0.039, 0.022, 0.018), (0.0095, 0.0085, 0.0078)),
    "middle": ((0.044, 0.026, 0.019), (0.0098, 0.0088, 0.0080)),
    "ring": ((0.041, 0.025, 0.019), (0.0093, 0.0083, 0.0076)),
    "pinky": ((0.033, 0.018, 0.017), (0.0085, 0.0076, 0.0070)),
}
MCP_POS = {"index": (0.0, 0.028, 0.092), "middle": (0.0, 0.009, 0.095), "ring": (0.0, -0.010, 0.091),
           "pinky": (0.0, -0.028, 0.083)}
ABD_RANGE = {"index": (-0.25, 0.3), "middle": (-0.2, 0.2), "ring": (-0.25, 0.2), "pinky": (-0.35, 0.25)}
FLEX_RANGE = ((-0.15, 1.6), (0.0, 1.9), (-0.1, 1.3))
THUMB_CMC = (0.014, 0.020, 0.028)
THUMB_DIR = (0.12, 0.70, 0.70)
THUMB_LEN = (0.046, 0.032, 0.028)
THUMB_RAD = (0.0125, 0.0098, 0.0088)
PALM_HALF = (0.013, 0.043, 0.050)  # x (thickness), y (width), z (length) half extents
PALM_CENTER = (0.0, -0.001, 0.046)

CONTYPE, CONAFFINITY = 2, 1  # like the robot hands: touch the world, not themselves


@dataclass(frozen=True)
class HumanHandPhysics:
    kp: float = 2.0
    damping: float = 0.05
    armature: float = 2e-4
    friction: float = 1.0
    force_limit: float = 0.8
    thumb_force_limit: float = 1.2


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def human_hand_spec(side: str = "right", scale: float = 1.0, physics: HumanHandPhysics | None = None,
                    prefix: str = "") -> mujoco.MjSpec:
    """A fixed-base human hand whose world frame is the wrist frame (see module docstring)."""
    if side not in ("right", "left"):
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")
    ph = physics or HumanHandPhysics()
    sgn = 1.0 if side == "right" else -1.0
    mir = np.array([1.0, sgn, 1.0])
    s = float(scale)

    def P(v):  # position, mirrored and scaled
        return (np.asarray(v, float) * mir * s).tolist()

    def A(v):  # joint axis under the mirror: a -> -M a for a reflection M (rotations keep their sense)
        return (_unit(v) * mir * (1.0 if side == "right" else -1.0)).tolist()

    spec = mujoco.MjSpec()
    spec.modelname = f"human_{side}"
    spec.compiler.degree = False
    spec.option.timestep = 1.0 / 480.0
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    base = spec.worldbody.add_body(name=f"{prefix}base")
    palm = base.add_body(name=f"{prefix}palm")
    g = palm.add_geom(name=f"{prefix}palm_geom", type=mujoco.mjtGeom.mjGEOM_BOX,
                      size=(np.array(PALM_HALF) * s).tolist(), pos=P(PALM_CENTER), density=1100)
    _style(g, ph)
    palm.add_site(name=f"{prefix}kp_0", pos=[0, 0, 0], size=[0.003, 0, 0], group=3)

    taxel_site = {}  # cell index -> (body, pos, size)
    bodies = {}

    def chain(name, root_pos, dirs, lens, rads, axes_list, ranges, kp_ids, seg_names):
        parent, pos = palm, np.asarray(root_pos, float)
        for k, (d, ln, r) in enumerate(zip(dirs, lens, rads)):
            body = parent.add_body(name=f"{prefix}{name}_{seg_names[k]}", pos=P(pos) if k == 0 else P(prev_vec))
            for j, (ax, rg) in enumerate(axes_list[k]):
                lo, hi = rg  # mirrored axes (-M a) keep each angle's meaning, so ranges carry over
                body.add_joint(name=f"{prefix}{name}_{seg_names[k]}_j{j}", type=mujoco.mjtJoint.mjJNT_HINGE,
                               axis=A(ax), range=[lo, hi], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                               damping=ph.damping, armature=ph.armature)
            end = np.asarray(d, float) * (ln - (r if k == len(lens) - 1 else 0.0))
            gg = body.add_geom(name=f"{prefix}{name}_{seg_names[k]}_geom", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                               fromto=[0, 0, 0] + P(end), size=[r * s, 0, 0], density=1100)
            _style(gg, ph)
            body.add_site(name=f"{prefix}kp_{kp_ids[k]}", pos=[0, 0, 0], size=[0.003, 0, 0], group=3)
            bodies[(name, k)] = (body, np.asarray(d, float), ln, r)
            parent, prev_vec = body, np.asarray(d, float) * ln
        # fingertip keypoint: on the distal pad, just short of the tip
        body, d, ln, r = bodies[(name, len(lens) - 1)]
        pad = _pad_normal(d, name)
        body.add_site(name=f"{prefix}kp_{kp_ids[-1]}", pos=P(d * (ln - 0.45 * r) + pad * 0.75 * r),
                      size=[0.003, 0, 0], group=3)

    finger_kp = {"index": (5, 6, 7, 8), "middle": (9, 10, 11, 12), "ring": (13, 14, 15, 16), "pinky": (17, 18, 19, 20)}
    for f, (lens, rads) in FINGER_GEOM.items():
        z = (0.0, 0.0, 1.0)
        axes = [[((1.0, 0.0, 0.0), ABD_RANGE[f]), ((0.0, 1.0, 0.0), FLEX_RANGE[0])],
                [((0.0, 1.0, 0.0), FLEX_RANGE[1])], [((0.0, 1.0, 0.0), FLEX_RANGE[2])]]
        chain(f, MCP_POS[f], [z, z, z], lens, rads, axes, None, finger_kp[f], ("proximal", "middle", "distal"))
    d = _unit(THUMB_DIR)
    flex_axis = _unit(np.cross(d, _pad_normal(d, "thumb")))  # curls the thumb toward its pad
    opp_axis = _unit((-0.15, 0.25, -1.0))  # swings the thumb from the side (+y) to the front (+x)
    thumb_axes = [[(opp_axis, (-0.2, 1.2)), (flex_axis, (-0.2, 0.8))], [(flex_axis, (-0.1, 1.0))],
                  [(flex_axis, (-0.2, 1.3))]]
    chain("thumb", THUMB_CMC, [d, d, d], THUMB_LEN, THUMB_RAD, thumb_axes, None, (1, 2, 3, 4),
          ("metacarpal", "proximal", "distal"))
    _add_taxels(spec, bodies, palm, side, s, prefix, P)
    _add_actuators(spec, ph, prefix)
    return spec


THUMB_PAD = (0.5, -1.0, 0.0)  # the thumb pad faces the index: flexion opposes it to the fingertips


def _pad_normal(d, finger=None):
    """Palmar direction of a segment along d at the zero pose (orthogonalised against d)."""
    x = np.array(THUMB_PAD if finger == "thumb" else (1.0, 0.0, 0.0))
    return _unit(x - np.dot(x, d) * np.asarray(d))


def _style(g, ph):
    g.contype, g.conaffinity = CONTYPE, CONAFFINITY
    g.condim = 4
    g.friction = [ph.friction, 0.005, 0.0001]
    g.rgba = [0.93, 0.78, 0.66, 1.0]


def _add_taxels(spec, bodies, palm, side, s, prefix, P):
    """One touch site per pressure cell, on the palmar side of its segment."""
    seg_of = {"tip": 2, "middle": 1, "proximal": 0}
    for cell in L.PRESSURE:
        region = str(L.REGION[cell])
        if region == "palm":
            continue
        finger, seg = region.split("_")
        body, d, ln, r = bodies[(finger, seg_of[seg])]
        local = int(cell - L.finger_taxels(finger)[0])  # 0..11: rows 0-1 tip, 2 middle, 3 proximal
        row, col = divmod(local, 3)
        along = (0.25 + 0.5 * row) if seg == "tip" else 0.5  # two rows on the fingertip
        nrm = _pad_normal(d, finger)
        side_dir = _unit(np.cross(d, nrm))
        ang = (col - 1) * 0.75  # rad around the segment: -43, 0, +43 degrees
        radial = np.cos(ang) * nrm + np.sin(ang) * side_dir
        center = d * ln * along + radial * r
        half_len = ln * (0.25 if seg == "tip" else 0.45)
        _taxel_site(body, f"{prefix}taxel_{cell}", P(center), d, radial, half_len * s, r * s * 0.36, 0.004 * s, side)
        spec.add_sensor(name=f"{prefix}taxel_{cell}", type=mujoco.mjtSensor.mjSENS_TOUCH,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"{prefix}taxel_{cell}")
    px, py, pz = PALM_HALF
    cells = L.region_taxels("palm")
    k = 0
    for r_i, width in enumerate(L.PALM_ROWS):
        z = PALM_CENTER[2] + pz * (0.8 - 0.4 * r_i)  # distal row first
        for c in range(width):
            y = PALM_CENTER[1] + py * (0.9 - 1.8 * (c + 0.5) / width)  # thumb side first
            cell = cells[k]
            k += 1
            palm.add_site(name=f"{prefix}taxel_{cell}", type=mujoco.mjtGeom.mjGEOM_BOX,
                          pos=P((px, y, z)), size=[0.004 * s, py * 0.9 / width * s, pz * 0.2 * s],
                          rgba=[0.2, 0.4, 1.0, 0.3], group=4)
            spec.add_sensor(name=f"{prefix}taxel_{cell}", type=mujoco.mjtSensor.mjSENS_TOUCH,
                            objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"{prefix}taxel_{cell}")


def _taxel_site(body, name, pos, d, radial, half_len, half_w, half_t, side):
    mir = np.array([1.0, 1.0 if side == "right" else -1.0, 1.0])
    ez = _unit(np.asarray(d) * mir)
    ex = _unit(np.asarray(radial) * mir)
    ey = np.cross(ez, ex)
    rot = np.stack([ex, ey, ez], 1)
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, rot.ravel())
    body.add_site(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=pos, quat=q.tolist(),
                  size=[half_t, half_w, half_len], rgba=[0.2, 0.4, 1.0, 0.3], group=4)



def _add_actuators(spec, ph, prefix):
    for j in spec.joints:
        lim = ph.thumb_force_limit if "thumb" in j.name else ph.force_limit
        a = spec.add_actuator(name=f"{j.name}_act", target=j.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        a.set_to_position(kp=ph.kp, kv=0.0)
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.ctrlrange = list(j.range)
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.forcerange = [-lim, lim]

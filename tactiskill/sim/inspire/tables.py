"""Inspire RH56 (dex-urdf variant) kinematic and inertial tables.

Numbers are transcribed from ``shared/reference/inspire_hand.md`` (§1.2–1.6, Appendix A), which
collects them from the dex-urdf URDFs. Lengths in metres, angles in radians, URDF conventions:
a joint origin is ``xyz`` plus fixed-axis ``rpy`` (R = Rz(yaw)·Ry(pitch)·Rx(roll)), the joint axis is
expressed in the child frame. This module holds data only; :mod:`.model` turns it into MJCF.
"""

from __future__ import annotations

from dataclasses import dataclass

FINGERS = ("thumb", "index", "middle", "ring", "pinky")
"""Finger order used everywhere in tactiskill (the MANO / glove order)."""

ACTUATOR_ORDER = ("pinky", "ring", "middle", "index", "thumb_bend", "thumb_rotation")
"""Order of the real hand's 6 actuators (every 6-value register block)."""


@dataclass(frozen=True)
class JointRow:
    name: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]
    lower: float
    upper: float
    mimic_of: str | None = None
    mimic_mult: float = 1.0
    mimic_offset: float = 0.0


_F_LIM = (0.0, 1.47)
_I_LIM = (-0.04545, 1.56)
_I_MIMIC = (1.06399, -0.04545)

BASE_RPY = {"right": (-1.57079, 0.0, 3.14159), "left": (-1.5707963, 0.0, 3.14159)}
"""Fixed ``base -> hand_base_link`` rotation."""


def _finger_rows(side: str) -> list[JointRow]:
    s = 1.0 if side == "right" else -1.0  # left mirrors palm z and link y, and flips axes
    if side == "right":
        prox = {
            "index": ((0.00028533, -0.13653, -0.032268), (-3.1067, 0.0, 0.0)),
            "middle": ((0.00028533, -0.1371, -0.01295), (-3.1416, 0.0, 0.0)),
            "ring": ((0.00028533, -0.13691, 0.0062872), (3.0892, 0.0, 0.0)),
            "pinky": ((0.00028533, -0.13571, 0.025488), (3.0369, 0.0, 0.0)),
        }
    else:
        prox = {
            "index": ((0.00028533, -0.13653, 0.032268), (-0.034907, 0.0, 0.0)),
            "middle": ((0.00028533, -0.1371, 0.01295), (0.0, 0.0, 0.0)),
            "ring": ((0.00028533, -0.13691, -0.0062872), (0.05236, 0.0, 0.0)),
            "pinky": ((0.00028533, -0.13571, -0.025488), (0.10472, 0.0, 0.0)),
        }
    inter_xyz = {
        "index": (-0.0026138, s * 0.032026, -0.001),
        "middle": (-0.0024229, s * 0.032041, -0.001),
        "ring": (-0.0024229, s * 0.032041, -0.001),
        "pinky": (-0.0024229, s * 0.032041, -0.001),
    }
    rows = []
    for f in ("index", "middle", "ring", "pinky"):
        xyz, rpy = prox[f]
        rows.append(
            JointRow(f"{f}_proximal_joint", "hand_base_link", f"{f}_proximal", xyz, rpy,
                     (0.0, 0.0, s), *_F_LIM)
        )
        rows.append(
            JointRow(f"{f}_intermediate_joint", f"{f}_proximal", f"{f}_intermediate",
                     inter_xyz[f], (0.0, 0.0, 0.0), (0.0, 0.0, s), *_I_LIM,
                     mimic_of=f"{f}_proximal_joint", mimic_mult=_I_MIMIC[0],
                     mimic_offset=_I_MIMIC[1])
        )
    return rows


def _thumb_rows(side: str) -> list[JointRow]:
    if side == "right":
        yaw_xyz, yaw_axis = (-0.01696, -0.0691, -0.02045), (0.0, 0.0, -1.0)
        pitch_xyz, pitch_rpy = (-0.0088099, 0.010892, -0.00925), (1.5708, 0.0, 2.8587)
        ax, ys = (0.0, 0.0, 1.0), 1.0
    else:
        yaw_xyz, yaw_axis = (-0.01696, -0.0691, 0.02045), (0.0, 0.0, 1.0)
        pitch_xyz, pitch_rpy = (0.0099867, 0.0098242, -0.0089), (-1.5708, 0.0, 0.16939)
        ax, ys = (0.0, 0.0, -1.0), -1.0
    return [
        JointRow("thumb_proximal_yaw_joint", "hand_base_link", "thumb_proximal_base", yaw_xyz,
                 (1.5708, -1.5708, 0.0), yaw_axis, 0.0, 1.308),
        JointRow("thumb_proximal_pitch_joint", "thumb_proximal_base", "thumb_proximal",
                 pitch_xyz, pitch_rpy, ax, 0.0, 0.6),
        JointRow("thumb_intermediate_joint", "thumb_proximal", "thumb_intermediate",
                 (0.04407, ys * 0.034553, -0.0008), (0.0, 0.0, 0.0), ax, 0.0, 0.8,
                 mimic_of="thumb_proximal_pitch_joint", mimic_mult=1.334),
        JointRow("thumb_distal_joint", "thumb_intermediate", "thumb_distal",
                 (0.020248, ys * 0.010156, -0.0012), (0.0, 0.0, 0.0), ax, 0.0, 0.4,
                 mimic_of="thumb_proximal_pitch_joint", mimic_mult=0.667),
    ]


def joint_rows(side: str) -> list[JointRow]:
    """The 12 revolute joints of one hand, parents before children (thumb first)."""
    if side not in ("right", "left"):
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")
    return _thumb_rows(side) + _finger_rows(side)


ACTUATED_JOINTS = (
    "pinky_proximal_joint",
    "ring_proximal_joint",
    "middle_proximal_joint",
    "index_proximal_joint",
    "thumb_proximal_pitch_joint",
    "thumb_proximal_yaw_joint",
)
"""Joints driven by the real hand's 6 actuators, in :data:`ACTUATOR_ORDER`."""


def actuated_limits(side: str) -> tuple[list[float], list[float]]:
    """(lower, upper) joint limits (rad) of the 6 actuated joints, in :data:`ACTUATOR_ORDER`."""
    rows = {r.name: r for r in joint_rows(side)}
    return [rows[j].lower for j in ACTUATED_JOINTS], [rows[j].upper for j in ACTUATED_JOINTS]

TIP_PARENT = {
    "thumb": "thumb_distal",
    "index": "index_intermediate",
    "middle": "middle_intermediate",
    "ring": "ring_intermediate",
    "pinky": "pinky_intermediate",
}

_TIP_RIGHT = {
    "thumb": (0.0202, 0.0140, -0.006),
    "index": (-0.0008, 0.045, -0.005),
    "middle": (-0.001, 0.048, -0.005),
    "ring": (-0.0008, 0.045, -0.005),
    "pinky": (-0.0008, 0.037, -0.005),
}


def tip_offsets(side: str) -> dict[str, tuple[float, float, float]]:
    """Fingertip frame positions in their parent link (left mirrors y)."""
    if side == "right":
        return dict(_TIP_RIGHT)
    return {f: (x, -y, z) for f, (x, y, z) in _TIP_RIGHT.items()}


@dataclass(frozen=True)
class Inertial:
    mass: float
    com: tuple[float, float, float]
    # ixx, iyy, izz, ixy, ixz, iyz (MuJoCo ``fullinertia`` order)
    full: tuple[float, float, float, float, float, float]


def _inertial(mass, com, ixx, ixy, ixz, iyy, iyz, izz) -> Inertial:
    return Inertial(mass, com, (ixx, iyy, izz, ixy, ixz, iyz))


INERTIALS_RIGHT = {
    "hand_base_link": _inertial(0.14143, (-0.0025264, -0.066047, 0.0019598),
                                1.2281e-4, 2.1711e-6, 1.7709e-6, 8.3832e-5, -1.6551e-6, 7.6663e-5),
    "thumb_proximal_base": _inertial(0.0018869, (-0.0048064, 0.0009382, -0.00757),
                                     5.816e-8, 1.4539e-8, 4.491e-9, 7.9161e-8, -1.8727e-9, 6.7433e-8),
    "thumb_proximal": _inertial(0.0066075, (0.021932, 0.012785, -0.0080386),
                                1.5686e-6, -7.8296e-7, 8.9143e-10, 1.7353e-6, -1.0191e-9, 2.786e-6),
    "thumb_intermediate": _inertial(0.0037847, (0.0095544, -0.0016282, -0.0071997),
                                    3.6981e-7, -9.8581e-8, -4.7469e-12, 3.2394e-7, 1.0939e-12,
                                    4.6531e-7),
    "thumb_distal": _inertial(0.0033441, (0.0092888, 0.0049529, -0.0060033),
                              1.3632e-7, -5.6788e-8, -9.2764e-11, 1.4052e-7, -1.2283e-10, 2.0026e-7),
    "index_proximal": _inertial(0.0042403, (0.0012259, 0.011942, -0.0060001),
                                6.6232e-7, -1.5775e-8, 1.8515e-12, 2.1146e-7, -5.0828e-12, 6.9398e-7),
    "index_intermediate": _inertial(0.0045683, (0.0019697, 0.019589, -0.005),
                                    7.6111e-7, 8.7637e-8, -3.7751e-13, 9.6076e-8, 9.9444e-13,
                                    7.8179e-7),
    "middle_proximal": _inertial(0.0042403, (0.001297, 0.011934, -0.0060001),
                                 6.6211e-7, -1.8461e-8, 1.8002e-12, 2.1167e-7, -6.6808e-12, 6.9397e-7),
    "middle_intermediate": _inertial(0.0050396, (0.001921, 0.020796, -0.005),
                                     9.5822e-7, 1.1425e-7, -2.4791e-12, 1.0646e-7, 5.9173e-12,
                                     9.8384e-7),
    "ring_proximal": _inertial(0.0042403, (0.001297, 0.011934, -0.0060002),
                               6.6211e-7, -1.8461e-8, 1.5793e-12, 2.1167e-7, -6.6868e-12, 6.9397e-7),
    "ring_intermediate": _inertial(0.0045683, (0.0021753, 0.019567, -0.005),
                                   7.6286e-7, 8.0635e-8, -6.1562e-13, 9.431e-8, 5.8619e-13, 7.8177e-7),
    "pinky_proximal": _inertial(0.0042403, (0.001297, 0.011934, -0.0060001),
                                6.6211e-7, -1.8461e-8, 1.6907e-12, 2.1167e-7, -6.9334e-12, 6.9397e-7),
    "pinky_intermediate": _inertial(0.0035996, (0.0024748, 0.016203, -0.0050031),
                                    4.3913e-7, 4.1418e-8, 3.7168e-11, 7.0247e-8, 5.8613e-11, 4.4867e-7),
}


@dataclass(frozen=True)
class Box:
    """A box given by its min/max corners in the link frame (m)."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]


@dataclass(frozen=True)
class Capsule:
    """A capsule between two points in the link frame (m)."""

    a: tuple[float, float, float]
    b: tuple[float, float, float]
    radius: float


def _mm_box(x0, x1, y0, y1, z0, z1) -> Box:
    return Box((x0 / 1e3, y0 / 1e3, z0 / 1e3), (x1 / 1e3, y1 / 1e3, z1 / 1e3))


def _mm_capsule(a, b, r) -> Capsule:
    return Capsule(tuple(v / 1e3 for v in a), tuple(v / 1e3 for v in b), r / 1e3)


# Right-hand collision primitives in the link frames (§1.6). Palm boxes are the URDF's exact boxes;
# finger links use the collision-mesh bounding boxes; thumb links are capsules along each link's
# segment sized to the mesh extents (their bounding boxes are diagonal and would be far too large).
PALM_BOXES_RIGHT = (
    _mm_box(-22.75, 16.35, -48.1, -27.9, -28.7, 28.7),
    _mm_box(-22.75, 16.35, -88.2, -48.2, -40.7, 40.7),
    _mm_box(-16.1, 16.1, -128.1, -88.1, -40.7, 40.7),
) + tuple(
    _mm_box(-7.85, 4.65, -139.55, -128.45, z - 4.45, z + 4.45) for z in (30.9, 11.8, -7.0, -26.2)
)
WRIST_FLANGE = (0.028, 0.0139, -0.0136)  # radius, half-length, y offset (cylinder along y)

LINK_COLLISION_RIGHT: dict[str, tuple[Box | Capsule, ...]] = {
    "thumb_proximal_base": (_mm_box(-15.0, 6.1, -8.7, 8.5, -14.2, 2.6),),
    "thumb_proximal": (_mm_capsule((4.0, 2.0, -8.0), (46.0, 33.0, -8.0), 9.0),),
    "thumb_intermediate": (_mm_capsule((-2.0, -2.0, -7.2), (19.0, 9.0, -7.2), 7.6),),
    "thumb_distal": (_mm_capsule((1.0, 1.0, -6.0), (14.5, 9.0, -6.0), 7.0),),
    **{
        f"{f}_proximal": (_mm_box(-10.1, 11.2, -4.0, 35.6, -13.1, 1.1),)
        for f in ("index", "middle", "ring", "pinky")
    },
    "index_intermediate": (_mm_box(-5.9, 10.9, -4.0, 45.2, -11.3, 1.3),),
    "middle_intermediate": (_mm_box(-6.1, 10.9, -4.0, 48.7, -11.3, 1.3),),
    "ring_intermediate": (_mm_box(-5.9, 10.9, -4.0, 45.2, -11.3, 1.3),),
    "pinky_intermediate": (_mm_box(-4.6, 10.8, -4.0, 37.5, -11.3, 1.3),),
}

# Tactile pads (touch-sensor sites), right hand, link frames. A touch sensor sums normal forces of
# contacts inside its site on its body, so each pad is a little larger than the surface it covers.
# Finger pads cover the palm side (-x) of the link plus the fingertip end; thumb pads cover the whole
# capsule (its pad side turns with the yaw joint, and a glove covers the thumb all round).
TIP_PADS_RIGHT: dict[str, Box | Capsule] = {
    "index": _mm_box(-8.9, 4.0, 12.0, 48.2, -13.8, 3.8),
    "middle": _mm_box(-9.1, 4.0, 13.0, 51.7, -13.8, 3.8),
    "ring": _mm_box(-8.9, 4.0, 12.0, 48.2, -13.8, 3.8),
    "pinky": _mm_box(-7.6, 4.0, 10.0, 40.5, -13.8, 3.8),
}
PROXIMAL_PAD_RIGHT = _mm_box(-13.1, -4.0, -4.0, 35.6, -15.6, 3.6)
MIDDLE_PAD_RIGHT = _mm_box(-8.9, -1.0, -4.0, 12.0, -13.8, 3.8)
PALM_PAD_RIGHT = _mm_box(-25.75, -4.85, -139.6, -27.9, -43.2, 43.2)


# The real hand's force per finger at the largest FORCE_SET command (raw 1000), from the fact sheet's
# force calibration: fingers about 6.5-7 N, the thumb's bend about 13 N.
FORCE_LIMIT_N = {"thumb": 13.0, "finger": 7.0}


PADS = (
    "thumb_tip", "index_tip", "middle_tip", "ring_tip", "pinky_tip",
    "thumb_middle", "index_middle", "middle_middle", "ring_middle", "pinky_middle",
    "thumb_proximal", "index_proximal", "middle_proximal", "ring_proximal", "pinky_proximal",
    "palm",
)
"""Touch pads of one hand. The first five are the fingertip pads that give F_sim [.., 5]."""

PAD_LINK = {
    "thumb_tip": "thumb_distal", "thumb_middle": "thumb_intermediate",
    "thumb_proximal": "thumb_proximal", "palm": "hand_base_link",
    **{f"{f}_tip": f"{f}_intermediate" for f in FINGERS[1:]},
    **{f"{f}_middle": f"{f}_intermediate" for f in FINGERS[1:]},
    **{f"{f}_proximal": f"{f}_proximal" for f in FINGERS[1:]},
}

MIRROR_AXIS_LEFT = {"hand_base_link": 2, "thumb_proximal_base": 0}
"""Local axis the left hand's link geometry mirrors (§1.3); every other link mirrors y (1)."""

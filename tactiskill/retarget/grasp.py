"""Can a reference grasp hold its object? Grasp-wrench feasibility of the hand's contacts.

At one frame, the contacts are the hand's collision samples (the full model) within ``within`` of the
object's surface; each pushes on the object along the surface's inward normal at its closest point,
with Coulomb friction ``mu`` (the cone as an ``edges``-sided pyramid inscribed in it). The grasp can
balance ``factor`` times the object's weight when non-negative edge forces exist whose total force is
``factor·m·g`` upward and whose total torque about the object's centre of mass is zero, with the normal
forces of each finger's links summing to no more than the real hand's limit for that finger
(:data:`~tactiskill.sim.inspire.tables.FORCE_LIMIT_N`: 7 N, the thumb 13 N; the palm, pushed by the arm,
:data:`PALM_LIMIT`). A linear programme (scipy's HiGHS) finds the largest weight a frame's contacts can
hold (its capacity); a report stores the capacities, so the share of frames that hold an object of any
mass (:func:`feasible_share`) needs no new retargeting when the manifest's mass changes.

The same module finds where the human presses (:func:`human_contacts`): per contact group of the
Inspire hand, whether its glove region carries force near the object, and the surface point it presses.
"""

from __future__ import annotations

import numpy as np
import torch
import trimesh
from scipy.optimize import linprog

from ..data import layout as L
from ..sim import geometry as G
from ..sim.inspire import FINGERS
from ..sim.inspire.tables import FORCE_LIMIT_N
from .geometry import ObjectSDF
from .kinematics import SEGMENT_LINKS, HandKinematics

GRAVITY = 9.81
MU = 1.0
EDGES = 8
WITHIN = 0.001  # m: a sample this close to the surface (or inside) is in contact
FACTOR = 1.2  # the weight the contacts must balance, in units of m·g
PALM_LIMIT = 50.0  # N
LIMITS = {f: FORCE_LIMIT_N["thumb" if f == "thumb" else "finger"] for f in FINGERS}  # N per finger


def limit_group(link: str) -> str:
    """The force limit a link shares: its finger's (all of a finger's links together) or the palm's."""
    finger = link.split("_")[0]
    return finger if finger in LIMITS else "palm"


def group_limit(group: str) -> float:
    """Normal-force limit (N) of a :func:`limit_group` (a finger's ~7 N, the thumb's ~13 N, the palm's)."""
    return LIMITS.get(group, PALM_LIMIT)


# the pads' glove regions and segment keypoints (MANO order), per finger: a pad takes the contact of the
# more pressing of them (a finger's middle segment lies on its Inspire pad link; the thumb's does not)
PAD_REGIONS = {"thumb": (("thumb_tip", (3, 4)),),
               **{f: ((f"{f}_tip", (k + 2, k + 3)), (f"{f}_middle", (k + 1, k + 2)))
                  for f, k in (("index", 5), ("middle", 9), ("ring", 13), ("pinky", 17))}}
GROUPS = len(PAD_REGIONS) + len(SEGMENT_LINKS)  # the pads, then the links of SEGMENT_LINKS


def human_contacts(taxel_force: np.ndarray, keypoints: np.ndarray, mesh: trimesh.Trimesh, obj_pos, obj_quat,
                   threshold: float, distance: float, segment_threshold: float = 0.0,
                   segment_regions=None) -> tuple[np.ndarray, np.ndarray]:
    """Where the human presses, per contact group (the 5 pads, then :data:`SEGMENT_LINKS`): ([T, 12]
    bool, [T, 12, 3] object-frame points). A group presses when its glove region carries more than
    ``threshold`` N (the links of :data:`SEGMENT_LINKS`: ``segment_threshold`` where it is > 0) and the
    segment (mean of its keypoints [T, 21, 3]) lies within ``distance`` of the object; its contact is the
    object's surface point closest to the segment. ``segment_regions`` (glove region names of :data:`SEGMENT_LINKS`,
    None: all) limits which links may press; the pads always may."""
    regions = [[*PAD_REGIONS[f]] for f in PAD_REGIONS] + [[(r, kps) for r in rs] for _, rs, kps in SEGMENT_LINKS]
    n_t = len(keypoints)
    force = np.zeros((n_t, GROUPS))
    centre = np.zeros((n_t, GROUPS, 3))
    for g, options in enumerate(regions):
        f = np.stack([taxel_force[:, L.region_taxels(r)].sum(-1) for r, _ in options], -1)  # [T, options]
        best = f.argmax(-1)
        force[:, g] = f.max(-1)
        c = np.stack([keypoints[:, list(kps)].mean(1) for _, kps in options], 1)  # [T, options, 3]
        centre[:, g] = c[np.arange(n_t), best]
    local = G.rotate(G.conj(obj_quat)[:, None], centre - obj_pos[:, None])
    closest, dist, _ = trimesh.proximity.ProximityQuery(mesh).on_surface(local.reshape(-1, 3))
    inside = mesh.contains(local.reshape(-1, 3))
    near = np.where(inside, 0.0, dist).reshape(n_t, GROUPS) < distance
    limit = np.full(GROUPS, float(threshold))
    if segment_threshold > 0:
        limit[len(PAD_REGIONS):] = float(segment_threshold)
    return (force > limit) & near & allowed_groups(segment_regions), closest.reshape(n_t, GROUPS, 3)


def allowed_groups(segment_regions=None) -> np.ndarray:
    """[GROUPS] bool: the pads, and the links of :data:`SEGMENT_LINKS` whose glove region is named in
    ``segment_regions`` (None: every link); an unknown name is refused, naming the option."""
    allowed = np.ones(GROUPS, dtype=bool)
    if segment_regions is not None:
        known = {r for _, rs, _ in SEGMENT_LINKS for r in rs}
        unknown = sorted(set(segment_regions) - known)
        if unknown:
            raise ValueError(f"dataset.retarget.segment_regions: unknown {unknown}; choose from {sorted(known)}")
        allowed[len(PAD_REGIONS):] = [any(r in segment_regions for r in rs) for _, rs, _ in SEGMENT_LINKS]
    return allowed


class Contacts:
    """The contacts of one hand with one object: the object's mesh (its frame) and signed-distance grid."""

    def __init__(self, kin: HandKinematics, mesh: trimesh.Trimesh, sdf: ObjectSDF):
        if kin.pad_index is None:
            raise ValueError("grasp feasibility needs the full collision model (dataset.retarget.collision_model=full)")
        self.kin, self.mesh, self.sdf = kin, mesh, sdf
        self.query = trimesh.proximity.ProximityQuery(mesh)
        group = np.empty(len(kin.sample_radius), dtype=object)
        for link, idx in kin.link_samples.items():
            group[idx.numpy()] = limit_group(link)
        self.group = group
        self.radius = kin.sample_radius.numpy().astype(np.float64)

    def at(self, q, wrist_pos, wrist_quat, obj_pos, obj_quat, within: float = WITHIN):
        """Per frame, (points [C, 3], inward normals [C, 3], limit groups [C]) in the world frame."""
        with torch.no_grad():
            _, _, samples = self.kin.world_points(torch.as_tensor(q, dtype=torch.float32),
                                                  torch.as_tensor(wrist_pos, dtype=torch.float32),
                                                  torch.as_tensor(G.to_matrix(wrist_quat), dtype=torch.float32))
        samples = samples.numpy().astype(np.float64)
        out = []
        for t in range(len(q)):
            local = G.rotate(G.conj(obj_quat[t])[None], samples[t] - obj_pos[t])
            # the grid's distance is within a cell of the exact one: look up exactly only what may touch
            cand = np.flatnonzero(self.sdf.numpy(local) - self.radius < within + 2 * self.sdf.res)
            if not len(cand):
                out.append((np.zeros((0, 3)), np.zeros((0, 3)), self.group[:0]))
                continue
            closest, dist, tri = self.query.on_surface(local[cand])
            inside = self.query.signed_distance(local[cand]) > 0  # trimesh: positive inside
            keep = np.where(inside, -dist, dist) - self.radius[cand] < within
            rot = G.to_matrix(obj_quat[t])
            n_in = -self.mesh.face_normals[tri[keep]] @ rot.T  # the force on the object points into it
            out.append((closest[keep] @ rot.T + obj_pos[t], n_in, self.group[cand[keep]]))
        return out


def capacity(points, normals, groups, com, mu: float = MU, edges: int = EDGES) -> float:
    """The largest weight (N) that forces within the friction cones at the contacts (world frame), each
    limit group's normal forces summed within :func:`group_limit` (a group name may carry a ``hand:``
    prefix), can hold against gravity with no net torque about ``com``; 0 where they cannot hold any."""
    if len(points) == 0:
        return 0.0
    n = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    helper = np.where(np.abs(n[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    t1 = np.cross(n, helper)
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    t2 = np.cross(n, t1)
    ang = 2 * np.pi * np.arange(edges) / edges
    # edge k of contact i: a unit normal force plus mu times a tangent direction (its normal part is 1)
    dirs = n[:, None] + mu * (np.cos(ang)[None, :, None] * t1[:, None] + np.sin(ang)[None, :, None] * t2[:, None])
    dirs = dirs.reshape(-1, 3)
    arms = np.repeat(points - com, edges, axis=0)
    # unknowns: the edge forces, then the weight W (maximised); forces (N) and torques (N·m) on a common
    # scale, torques over a 5 cm lever: total force (0, 0, W), total torque 0
    a_eq = np.concatenate([dirs.T, np.cross(arms, dirs).T / 0.05], 0)  # [6, C*E]
    a_eq = np.concatenate([a_eq, -np.array([[0.0], [0.0], [1.0], [0.0], [0.0], [0.0]])], 1)
    groups = np.asarray(groups, dtype=object)
    names = sorted(set(groups))
    a_ub = np.stack([np.r_[np.repeat(groups == g, edges).astype(float), 0.0] for g in names])
    b_ub = np.array([group_limit(g.rsplit(":", 1)[-1]) for g in names])
    cost = np.zeros(len(dirs) + 1)
    cost[-1] = -1.0
    res = linprog(cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=np.zeros(6), bounds=(0, None), method="highs")
    return float(res.x[-1]) if res.status == 0 else 0.0


def balance(points, normals, groups, com, weight: float, mu: float = MU, edges: int = EDGES) -> bool:
    """Whether the contacts can hold ``weight`` (N): :func:`capacity` at least ``weight`` (within 1e-6 N)."""
    if weight <= 0:
        return True
    return capacity(points, normals, groups, com, mu, edges) >= weight - 1e-6


def lift_frames(obj_pos: np.ndarray, rise: float = 0.01) -> np.ndarray:
    """[T] bool: the frames where the object is off the table (``rise`` above its first position)."""
    return obj_pos[:, 2] - obj_pos[0, 2] >= rise


def feasibility(hands: list[tuple[Contacts, np.ndarray, np.ndarray, np.ndarray]], obj_pos, obj_quat,
                com_local: np.ndarray) -> dict:
    """The weight each lift frame's contacts (of every hand in ``hands``: (contacts, q, wrist_pos,
    wrist_quat)) can hold, independent of the object's mass: {"lift_frames", "capacity_n": [per frame]}
    (:func:`feasible_share` turns it into the share that holds a given mass)."""
    frames = np.flatnonzero(lift_frames(obj_pos))
    if not len(frames):
        return {"lift_frames": 0, "capacity_n": []}
    cap = hands_capacity(hands, frames, obj_pos, obj_quat, com_local)
    return {"lift_frames": int(len(frames)), "capacity_n": [round(float(c), 4) for c in cap]}


def hands_capacity(hands: list[tuple[Contacts, np.ndarray, np.ndarray, np.ndarray]], frames, obj_pos, obj_quat,
                   com_local: np.ndarray) -> np.ndarray:
    """[len(frames)] the :func:`capacity` of every hand's contacts together (``hands``: (contacts, q,
    wrist_pos, wrist_quat) over all frames; each hand's finger limits its own) at the given frames."""
    per_hand = [c.at(q[frames], wp[frames], wq[frames], obj_pos[frames], obj_quat[frames]) for c, q, wp, wq in hands]
    cap = np.zeros(len(frames))
    for i, t in enumerate(frames):
        pts = np.concatenate([h[i][0] for h in per_hand])
        nrm = np.concatenate([h[i][1] for h in per_hand])
        groups = [f"{k}:{g}" for k, h in enumerate(per_hand) for g in h[i][2]]
        cap[i] = capacity(pts, nrm, groups, obj_pos[t] + G.rotate(obj_quat[t], com_local))
    return cap


def held_share(capacity_n, mass: float, factor: float = FACTOR) -> float:
    """The share of capacities (N) that hold ``factor`` times the weight of ``mass`` (kg)."""
    return float(np.mean(np.asarray(capacity_n) >= factor * mass * GRAVITY - 1e-6))


def feasible_share(report: dict, mass: float, factor: float = FACTOR) -> float | None:
    """The share of a :func:`feasibility` report's lift frames whose contacts hold ``factor`` times the
    weight of ``mass`` (kg); None without lift frames. A report cached before capacities were stored
    carries its share at the mass of the time (``feasible_share``)."""
    if not report.get("lift_frames"):
        return None
    if "capacity_n" not in report:
        return report.get("feasible_share")
    return held_share(report["capacity_n"], mass, factor)

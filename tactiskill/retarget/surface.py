"""The hand's signed distances to an object during retargeting, and the sample culling that makes
them cheap.

A hand is a set of surface samples (the full collision model: every collision geom of the MuJoCo
hand, as points with radii; the sparse one: a few hand-placed points). The refinement attracts some
groups of samples to the object's surface (a group's distance is the least of its samples'): the
fingertip pads (``kin.pad_index``) and, where the human presses with them, the palm and the proximal
links (:data:`~.kinematics.SEGMENT_LINKS`). The object's sharp edges (:func:`sharp_edges`) and a point's
distance to them serve the refinement's opt-in edge term.
"""

from __future__ import annotations

import numpy as np
import torch

from .geometry import ObjectSDF
from .kinematics import PAD_DEPTH, HandKinematics


def object_frame(points: torch.Tensor, obj_pos: torch.Tensor, obj_rot: torch.Tensor) -> torch.Tensor:
    """World points [T, N, 3] into the object frame (obj_rot [T, 3, 3])."""
    return torch.einsum("tji,tnj->tni", obj_rot, points - obj_pos[:, None])


def surface_distances(kin: HandKinematics, sdf: ObjectSDF, tips_world, samples_world, obj_pos, obj_rot,
                      near: _NearSet | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Signed distances (m, < 0 inside) to the object of the hand's surface samples [T, S] and of each
    fingertip pad [T, 5]: with ``kin.collision == "full"`` the samples carry radii and a pad is its
    distal link's collision geometry; with ``sparse`` a pad is its tip site minus :data:`PAD_DEPTH`.
    ``near`` (full model) evaluates the SDF only at the samples it keeps (see :class:`_NearSet`)."""
    local = object_frame(samples_world, obj_pos, obj_rot)
    surface = (sdf(local) if near is None else near(sdf, local)) - kin.sample_radius
    if kin.pad_index is not None:
        return surface, surface[..., kin.pad_index].amin(-1)
    return surface, sdf(object_frame(tips_world, obj_pos, obj_rot)) - PAD_DEPTH


CULL_MARGIN = 0.005  # m: a sample is looked up if it may be this close to the object (or closer)
CULL_EVERY = 10  # calls between full looks at every sample
LIPSCHITZ = 3.0  # bound on |grad phi| of the interpolated grid: sqrt(3) inside it, + 1 for the fallback
FAR = 1.0  # m: the distance given to a sample that is not looked up
CULL = True  # False: look up every sample on every call (the reference the culling must match)


class _NearSet:
    """The surface samples [T, S] an optimisation must look up in the SDF. Every :data:`CULL_EVERY`
    calls all samples are looked up (without gradient); in between, each sample's surface distance
    lies within that value ± :data:`LIPSCHITZ` times how far it has moved since. A sample is looked up
    if its lower bound is under :data:`CULL_MARGIN`, or if it belongs to a group of ``groups`` [G, P]
    (sample indices) marked in ``keep`` [T, G] (a group attracted to the surface wherever it is) and
    its lower bound is under the group's least upper bound (it may be the group's nearest sample). A
    sample left out gets :data:`FAR`: it is provably outside the object, where the penetration loss is
    zero with zero gradient as at its true distance, and never the nearest sample of an attracted
    group; the looked-up values are the same numbers, so the optimisation is the same to the last bit
    while most of a sequence's ~0.5 M samples per iteration are not looked up."""

    def __init__(self, kin: HandKinematics, keep: torch.Tensor, groups: torch.Tensor):
        self.keep, self.groups = keep.bool()[..., None], groups
        self.radius, self.calls = kin.sample_radius, 0
        self.at = self.surface = None

    def __call__(self, sdf: ObjectSDF, local: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            if self.calls % CULL_EVERY == 0:
                self.at, self.surface = local.detach().clone(), sdf(local) - self.radius
                lo = hi = self.surface
            else:
                slack = LIPSCHITZ * torch.linalg.norm(local - self.at, dim=-1)
                lo, hi = self.surface - slack, self.surface + slack
            mask = lo < CULL_MARGIN
            group_lo = lo[:, self.groups]  # [T, G, P]
            nearest = (group_lo <= hi[:, self.groups].amin(-1, keepdim=True)) & self.keep
            mask[:, self.groups] |= nearest
        self.calls += 1
        return local.new_full(local.shape[:-1], FAR).index_put((mask,), sdf(local[mask]))


def near_set(kin: HandKinematics, keep: torch.Tensor, groups: torch.Tensor | None = None) -> _NearSet | None:
    """The culling for a full-model optimisation that attracts the groups ``groups`` [G, P] (default:
    the pads) where ``keep`` [T, G] is set (None: the sparse model, or :data:`CULL` off)."""
    if not CULL or kin.pad_index is None:
        return None
    return _NearSet(kin, keep, kin.pad_index if groups is None else groups)


def penetration(kin: HandKinematics, surface: torch.Tensor, pads: torch.Tensor, squeeze: float) -> torch.Tensor:
    """Squared penetration per frame [T]: surface samples below 0 (full model: below -squeeze, the pads'
    own allowance, since pads are samples too), pads below -squeeze."""
    if kin.pad_index is not None:
        return torch.relu(-surface - squeeze).pow(2).sum(-1)
    return torch.relu(-surface).pow(2).sum(-1) + torch.relu(-pads - squeeze).pow(2).sum(-1)


def below_table(kin: HandKinematics, samples: torch.Tensor, table_z: float) -> torch.Tensor:
    """Squared depth of the hand's samples [T, S, 3] (world) under the table top at ``table_z``, summed per
    frame [T] (a sample's sphere must clear it)."""
    return torch.relu(table_z - (samples[..., 2] - kin.sample_radius)).pow(2).sum(-1)


SHARP_DEG = 30.0  # an edge between faces this far from coplanar is a sharp edge (a box's, a can's rims)


def sharp_edges(sdf: ObjectSDF, degrees: float = SHARP_DEG) -> tuple[torch.Tensor, torch.Tensor]:
    """The object's sharp edges as segments (ends [E, 3] and [E, 3], object frame)."""
    mesh = sdf.mesh
    keep = mesh.face_adjacency_angles > np.radians(degrees)
    ends = mesh.vertices[mesh.face_adjacency_edges[keep]]  # [E, 2, 3]
    t = torch.as_tensor(ends, dtype=torch.float32).reshape(-1, 2, 3)
    return t[:, 0], t[:, 1]


def edge_distance(points: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Distance (m) from points [..., 3] to the nearest of the segments a-b [E, 3] ([...]; inf if none)."""
    if not len(a):
        return points.new_full(points.shape[:-1], float("inf"))
    ab = b - a
    rel = points[..., None, :] - a  # [..., E, 3]
    u = ((rel * ab).sum(-1) / (ab * ab).sum(-1).clamp_min(1e-12)).clamp(0.0, 1.0)
    return torch.linalg.norm(rel - u[..., None] * ab, dim=-1).amin(-1)


def pad_points(kin: HandKinematics, samples_local: torch.Tensor, surface: torch.Tensor) -> torch.Tensor:
    """Each pad's sample nearest the surface [T, 5, 3] (object frame; full model), where it touches."""
    idx = kin.pad_index  # [5, P] (padded with repeats)
    nearest = surface[..., idx].argmin(-1)  # [T, 5]
    chosen = torch.gather(idx.expand(len(surface), -1, -1), 2, nearest[..., None])[..., 0]  # [T, 5]
    return torch.gather(samples_local, 1, chosen[..., None].expand(-1, -1, 3))

"""The thumb across the object from the fingers: the refinement's opt-in opposition term.

In most reference grasps the pads-only refinement puts the thumb's pad on the face nearest the human's
thumb tip, which for the Inspire hand is often a face adjacent to the fingers' (the thumb's normal 80-106
degrees from the fingers': an L, not a pinch), since the human presses with the thumb's base where the
robot has no matching surface. An L squeezes the object against nothing; a pinch holds it by friction.

At a contact interval's reference frame, once the pads are on the surface, :func:`opposing_point` finds
the surface point across the object from the pressing fingers (a ray from the centroid of the contacts
on the face most of the force presses on, weighted by the human's finger forces, along their mean inward
normal, to where it leaves the object), and :func:`oppose` pulls the thumb's pad onto it while the
fingers' tips stay where they press (the propagation then keeps the thumb there while it presses), so that
the fingers' squeeze meets the thumb's on one line. Measured on the default data it lifts fewer objects
than the pads-only refinement (``docs/experiments/lifts.md``), so it is off by default.
"""

from __future__ import annotations

import numpy as np
import torch
import trimesh

from .geometry import ObjectSDF
from .kinematics import HandKinematics
from .surface import object_frame, pad_points

MIN_DEPTH = 0.004  # m: a ray must cross at least this much of the object (a thinner cut is no opposition)
STEP = 0.0005  # m: the ray's sampling step through the object's signed-distance grid
REACH = 0.3  # m: the longest ray


def opposing_point(sdf: ObjectSDF, pads: np.ndarray, force: np.ndarray, active: np.ndarray) -> np.ndarray | None:
    """The surface point (object frame [3]) across the object from the pressing fingers' pads, or None
    where the thumb or every finger is idle, or the ray leaves the object within :data:`MIN_DEPTH`.
    ``pads`` [5, 3]: each pad's contact point (object frame); ``force`` [5]: the human's finger forces
    (N, the fingers' weights); ``active`` [5]: the fingers pressing (thumb first)."""
    fingers = np.flatnonzero(np.asarray(active[1:], dtype=bool)) + 1
    if not active[0] or not len(fingers):
        return None
    w = np.maximum(np.asarray(force, dtype=np.float64)[fingers], 1e-3)
    closest, _, tri = trimesh.proximity.closest_point(sdf.mesh, np.asarray(pads, dtype=np.float64)[fingers])
    normals = -sdf.mesh.face_normals[tri]  # each finger's push, into the object
    # the face most of the force presses on: the finger normal that the most force agrees with, then the fingers
    # within 45 degrees of it (a pad on an adjacent face or an edge does not tilt the line)
    agree = (w[None] * np.clip(normals @ normals.T, 0.0, None)).sum(1)
    keep = normals @ normals[int(np.argmax(agree))] > np.cos(np.pi / 4)
    n = (w[keep, None] * normals[keep]).sum(0)
    if np.linalg.norm(n) < 1e-6:
        return None
    n /= np.linalg.norm(n)
    centre = (w[keep, None] * closest[keep]).sum(0) / w[keep].sum()
    s = np.arange(0.0, REACH, STEP)
    phi = sdf.numpy(centre + s[:, None] * n)
    inside = np.flatnonzero(phi < 0)
    if not len(inside):
        return None
    after = np.flatnonzero((phi >= 0) & (s > s[inside[0]]))
    if not len(after):
        return None
    k = after[0]  # the first sample past the far surface: interpolate the crossing
    exit_s = s[k - 1] + STEP * (-phi[k - 1]) / max(phi[k] - phi[k - 1], 1e-9)
    if exit_s - s[inside[0]] < MIN_DEPTH:
        return None
    return centre + exit_s * n


def across_goal(kin: HandKinematics, sdf: ObjectSDF, samples: torch.Tensor, obj_pos: torch.Tensor, obj_rot: torch.Tensor,
                active: np.ndarray, force: np.ndarray | None = None) -> torch.Tensor | None:
    """:func:`opposing_point` for one frame's hand samples [1, S, 3] (world; the object at ``obj_pos`` [1, 3],
    ``obj_rot`` [1, 3, 3]), its pads where they touch; ``force`` None weights the fingers equally."""
    local = object_frame(samples, obj_pos, obj_rot)
    pads = pad_points(kin, local, sdf(local) - kin.sample_radius)[0].numpy()
    goal = opposing_point(sdf, pads, np.ones(5) if force is None else force, active)
    return None if goal is None else torch.as_tensor(goal, dtype=torch.float32)


def thumb_pull(kin: HandKinematics, samples_local: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """Per frame [T], the squared distance (m²) from the thumb pad's sample nearest ``goal`` [3] to it
    (``samples_local`` [T, S, 3], object frame)."""
    return ((samples_local[:, kin.pad_index[0]] - goal) ** 2).sum(-1).amin(-1)


def oppose(kin: HandKinematics, sdf: ObjectSDF, points, loss, optimise, obj_pos, obj_rot, active: np.ndarray,
           force: np.ndarray | None, weight: float) -> torch.Tensor | None:
    """The refinement's reference frame, once its pads touch: find the point across (:func:`across_goal`)
    and re-optimise ``loss`` plus ``weight`` times the thumb's pull onto it and the pressing fingers' tips
    held where they are (object frame), so that the thumb moves round the object, not the fingers. ``points``:
    the frame's (keypoints, tips, samples) now; ``optimise(f)`` minimises f. Returns the point (None: no
    opposition at this frame, nothing optimised)."""
    with torch.no_grad():
        _, tips, samples = points()
        goal = across_goal(kin, sdf, samples, obj_pos, obj_rot, active, force)
        held = object_frame(tips, obj_pos, obj_rot)
    if goal is None:
        return None
    fingers = torch.as_tensor(np.asarray(active, dtype=np.float32)[1:])

    def opposed():
        _, tips, samples = points()
        hold = (fingers * ((object_frame(tips, obj_pos, obj_rot) - held)[:, 1:] ** 2).sum(-1)).sum()
        return loss() + weight * (thumb_pull(kin, object_frame(samples, obj_pos, obj_rot), goal).sum() + hold)

    optimise(opposed)
    return goal

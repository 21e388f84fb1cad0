"""Differentiable Inspire forward kinematics with pytorch-kinematics, built from ``hand_spec`` MJCF.

One source of truth: the chain is parsed from the same MjSpec the simulator compiles. Points are
returned in the world frame given a wrist (base) pose, batched over frames.
"""

from __future__ import annotations

from functools import lru_cache

import mujoco
import numpy as np
import pytorch_kinematics as pk
import pytorch_kinematics.mjcf as pk_mjcf
import torch

from ..sim.inspire import FINGERS, hand_spec

# pytorch-kinematics 0.10 keys its joint-type map by mjtJoint enum members, which MuJoCo 4 no longer
# hashes like the numpy ints its model views return: give it plain-int keys.
pk_mjcf.JOINT_TYPE_MAP = {int(mujoco.mjtJoint.mjJNT_HINGE): "revolute", int(mujoco.mjtJoint.mjJNT_SLIDE): "prismatic"}

# Human 21-keypoint index -> robot frame (ManipTrans' MANO -> Inspire body mapping, see the fact sheet)
KEYPOINT_FRAMES = {
    1: "thumb_proximal_base", 2: "thumb_intermediate", 3: "thumb_distal", 4: "thumb_tip",
    5: "index_proximal", 6: "index_intermediate", 8: "index_tip",
    9: "middle_proximal", 10: "middle_intermediate", 12: "middle_tip",
    13: "ring_proximal", 14: "ring_intermediate", 16: "ring_tip",
    17: "pinky_proximal", 18: "pinky_intermediate", 20: "pinky_tip",
}
TIP_WEIGHTS = {"thumb": 25.0, "index": 20.0, "middle": 10.0, "ring": 7.0, "pinky": 5.0}
TIP_KEYPOINTS = (4, 8, 12, 16, 20)
PAD_DEPTH = 0.005  # m from a tip site to the pad surface (fingers 5.1 mm, thumb ~5 mm)
DISTAL_LINKS = {f: "thumb_distal" if f == "thumb" else f"{f}_intermediate" for f in FINGERS}  # carry the tip pads
# the 15 tracked bodies (keypoint-mapped frames without thumb_proximal_base), in KEYPOINT_FRAMES order
TRACKED_KEYPOINTS = tuple(k for k in sorted(KEYPOINT_FRAMES) if KEYPOINT_FRAMES[k] != "thumb_proximal_base")
TRACKED_FRAMES = tuple(KEYPOINT_FRAMES[k] for k in TRACKED_KEYPOINTS)
# The kinematic baseline's bodies: every Inspire link but the wrist (17), the tracked ones first (the
# observation reads those 15); the thumb's two base links both stand for the human thumb CMC (keypoint 1).
HAND_BODIES = (*TRACKED_FRAMES, "thumb_proximal_base", "thumb_proximal")
HUMAN_KEYPOINT = {**{f: k for k, f in KEYPOINT_FRAMES.items()}, "thumb_proximal": 1}  # body -> human keypoint
LEVEL1 = ("index_proximal", "middle_proximal", "thumb_proximal")
TIPS = tuple(f for f in HAND_BODIES if f.endswith("_tip"))
LEVEL2 = tuple(f for f in HAND_BODIES if f not in LEVEL1 and f not in TIPS)
# The links besides the pads that the refinement attracts where the human presses with the matching glove
# region (the glove-to-Inspire region map of the fact sheet): link group, glove regions, and the human
# keypoints whose mean is that segment's position (MANO order). A finger's middle segment is already its pad
# link (*_intermediate), attracted with the finger.
SEGMENT_LINKS = (
    (("hand_base_link",), ("palm",), (0, 5, 9, 13, 17)),
    (("thumb_proximal_base", "thumb_proximal"), ("thumb_proximal",), (1, 2)),
    (("thumb_intermediate",), ("thumb_middle",), (2, 3)),
    *(((f"{f}_proximal",), (f"{f}_proximal",), (k, k + 1)) for f, k in (("index", 5), ("middle", 9), ("ring", 13),
                                                                       ("pinky", 17))),
)

# Sample points on the palm-facing surfaces of the distal links, for penetration checks (link frame, m)
_FINGER_PAD_SAMPLES = [(-0.0059, y, -0.005) for y in (0.005, 0.015, 0.025, 0.035)]
SURFACE_SAMPLES = {
    **{f"{f}_intermediate": _FINGER_PAD_SAMPLES for f in FINGERS[1:]},
    **{f"{f}_proximal": [(-0.0101, y, -0.006) for y in (0.008, 0.02, 0.03)] for f in FINGERS[1:]},
    "thumb_distal": [(0.008, 0.004, -0.006 - 0.007), (0.014, 0.008, -0.006 - 0.007)],
}


COLLISION_MODELS = ("sparse", "full")  # RetargetConfig.collision_model
DISTAL_SPACING, LINK_SPACING = 0.008, 0.016  # m between surface samples of the pad links / the other links


def collision_geoms(model: mujoco.MjModel, body: str) -> list[int]:
    """Ids of the geoms of ``body`` that take part in collisions (contype or conaffinity set)."""
    bid = model.body(body).id
    return [g for g in range(model.ngeom) if model.geom_bodyid[g] == bid and (model.geom_contype[g] or model.geom_conaffinity[g])]


def link_surface(model: mujoco.MjModel, body: str, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """A link's collision geometry as points and radii in its body frame, such that the geometry's
    signed distance to an object is min_i(sdf(p_i) - r_i): a box is a grid on its surface (radius 0),
    a capsule or cylinder its axis (radius = the geom's; a cylinder's flat caps count as rounded)."""
    pts, rad = [], []
    for g in collision_geoms(model, body):
        size, kind = model.geom_size[g], int(model.geom_type[g])
        if kind == int(mujoco.mjtGeom.mjGEOM_BOX):
            axes = [np.linspace(-h, h, max(2, int(np.ceil(2 * h / spacing)) + 1)) for h in size]
            grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
            local = grid[np.isclose(np.abs(grid), size, atol=1e-9).any(-1)]  # surface points only
            r = np.zeros(len(local))
        elif kind in (int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_CYLINDER)):
            z = np.linspace(-size[1], size[1], max(2, int(np.ceil(2 * size[1] / spacing)) + 1))
            local = np.stack([np.zeros_like(z), np.zeros_like(z), z], -1)
            r = np.full(len(local), size[0])
        else:
            raise ValueError(f"link_surface: geom {model.geom(g).name!r} of {body!r} is not a box, capsule or cylinder")
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[g])
        pts.append(local @ rot.reshape(3, 3).T + model.geom_pos[g])
        rad.append(r)
    if not pts:
        return np.zeros((0, 3)), np.zeros(0)
    return np.concatenate(pts), np.concatenate(rad)


class HandKinematics:
    """FK of one Inspire hand: joint order ``joint_names``; all outputs in metres."""

    def __init__(self, side: str, dtype=torch.float32, device="cpu", collision: str = "sparse"):
        """``collision``: ``sparse`` checks a few hand-placed points on the finger links and models each
        pad as the tip site minus :data:`PAD_DEPTH`; ``full`` samples every collision geom of the hand
        (palm and thumb links included) from the MuJoCo model, and a pad is its distal link's geometry."""
        if collision not in COLLISION_MODELS:
            raise KeyError(f"dataset.retarget.collision_model: unknown {collision!r}; choose one of {COLLISION_MODELS}")
        self.side, self.collision = side, collision
        self.chain = pk.build_chain_from_mjcf(hand_spec(side).to_xml()).to(dtype=dtype, device=device)
        self.joint_names = self.chain.get_joint_parameter_names()
        lo, hi = self.chain.get_joint_limits()
        self.lower = torch.tensor(lo, dtype=dtype, device=device)
        self.upper = torch.tensor(hi, dtype=dtype, device=device)
        self.keypoints = sorted(KEYPOINT_FRAMES)
        w = []
        for k in self.keypoints:
            name = KEYPOINT_FRAMES[k]
            w.append(TIP_WEIGHTS[name.split("_")[0]] if name.endswith("_tip") else 1.0)
        self.keypoint_weights = torch.tensor(w, dtype=dtype, device=device)
        self.tip_frames = [f"{f}_tip" for f in FINGERS]
        self.samples = [(link, torch.tensor(pts, dtype=dtype, device=device)) for link, pts in SURFACE_SAMPLES.items()]
        if side == "left":  # link-local y mirrors on the left hand
            mirror = torch.tensor([1.0, -1.0, 1.0], dtype=dtype, device=device)
            self.samples = [(link, pts * mirror) for link, pts in self.samples]
        self.sample_radius = torch.zeros(sum(len(p) for _, p in self.samples), dtype=dtype, device=device)
        self.pad_index = None  # [5, P] sample indices of each finger's distal link (full model)
        if collision == "full":
            self._full_surface(dtype, device)
        self.dtype, self.device = dtype, device
        self._frames = list(dict.fromkeys([*(KEYPOINT_FRAMES[k] for k in self.keypoints), *self.tip_frames,
                                           *(s for s, _ in self.samples)]))
        self._frame_indices = self.chain.get_frame_indices(*self._frames)

    def _full_surface(self, dtype, device) -> None:
        model = hand_spec(self.side).compile()  # the MuJoCo model's own (per-side) collision geometry
        frames = set(self.chain.get_frame_names(exclude_fixed=False))
        distal = {DISTAL_LINKS[f]: f for f in FINGERS}
        self.samples, radius, pads, start = [], [], {}, 0
        self.link_samples = {}  # link -> its sample indices
        for b in range(1, model.nbody):
            name = model.body(b).name
            if name not in frames:
                continue
            pts, r = link_surface(model, name, DISTAL_SPACING if name in distal else LINK_SPACING)
            if not len(pts):
                continue
            self.samples.append((name, torch.tensor(pts, dtype=dtype, device=device)))
            radius.append(torch.tensor(r, dtype=dtype, device=device))
            self.link_samples[name] = torch.arange(start, start + len(pts))
            if name in distal:
                pads[distal[name]] = self.link_samples[name]
            start += len(pts)
        self.sample_radius = torch.cat(radius)
        self.pad_index = padded_index([pads[f] for f in FINGERS]).to(device)

    def group_index(self, groups) -> torch.Tensor:
        """[G, P] sample indices of each group of links (full model; a group's last index repeats)."""
        if self.pad_index is None:
            raise ValueError("link groups need the full collision model (dataset.retarget.collision_model=full)")
        return padded_index([torch.cat([self.link_samples[link] for link in g]) for g in groups]).to(self.device)

    def local_all(self, q: torch.Tensor) -> dict:
        """Transforms (base frame) of every frame the points need, {name: [B, 4, 4]}."""
        fk = self.chain.forward_kinematics(q, frame_indices=self._frame_indices)
        return {f: fk[f].get_matrix() for f in self._frames}

    def frame_positions(self, q, wrist_pos, wrist_rot, frames) -> torch.Tensor:
        """World positions [B, len(frames), 3] of chain frames ``frames`` (their origins)."""
        fk = self.chain.forward_kinematics(q, frame_indices=self.chain.get_frame_indices(*frames))
        local = torch.stack([fk[f].get_matrix()[:, :3, 3] for f in frames], 1)
        return wrist_pos[:, None] + torch.einsum("bij,bkj->bki", wrist_rot, local)

    def world_points(self, q, wrist_pos, wrist_rot):
        """Keypoint-mapped frames [B, K, 3], tips [B, 5, 3] and surface samples [B, S, 3] in world."""
        mats = self.local_all(q)

        def to_world(p):
            return wrist_pos[:, None] + torch.einsum("bij,bkj->bki", wrist_rot, p)

        kp = torch.stack([mats[KEYPOINT_FRAMES[k]][:, :3, 3] for k in self.keypoints], 1)
        tips = torch.stack([mats[f][:, :3, 3] for f in self.tip_frames], 1)
        samples = [torch.einsum("bij,kj->bki", mats[link][:, :3, :3], pts) + mats[link][:, None, :3, 3]
                   for link, pts in self.samples]
        samples = torch.cat(samples, 1) if samples else tips[:, :0]
        return to_world(kp), to_world(tips), to_world(samples)


def padded_index(rows: list[torch.Tensor], width: int | None = None) -> torch.Tensor:
    """Rows of indices [G, width], each padded by repeating its last index (harmless under a min)."""
    width = width or max(len(r) for r in rows)
    return torch.stack([torch.cat([r, r[-1:].expand(width - len(r))]) for r in rows])


@lru_cache(maxsize=8)
def hand_kinematics(side: str, collision: str = "sparse") -> HandKinematics:
    return HandKinematics(side, collision=collision)


def rot6d_to_matrix(x: torch.Tensor) -> torch.Tensor:
    """Continuous 6D rotation (two columns) to a rotation matrix [..., 3, 3] (Zhou et al.)."""
    a, b = x[..., :3], x[..., 3:]
    e1 = torch.nn.functional.normalize(a, dim=-1)
    e2 = torch.nn.functional.normalize(b - (e1 * b).sum(-1, keepdim=True) * e1, dim=-1)
    e3 = torch.cross(e1, e2, dim=-1)
    return torch.stack([e1, e2, e3], -1)


def matrix_to_rot6d(m: torch.Tensor) -> torch.Tensor:
    return torch.cat([m[..., :, 0], m[..., :, 1]], -1)


def keypoint_targets(keypoints: np.ndarray) -> np.ndarray:
    """The human keypoints that have a robot counterpart, in :data:`KEYPOINT_FRAMES` order."""
    return keypoints[:, sorted(KEYPOINT_FRAMES)]

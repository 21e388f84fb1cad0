"""``DemoBank``: processed demonstrations stacked into padded torch tensors for per-world lookup.

Every field is ``[D, T_max, H, ...]`` (D demos, H hands of the robot config); a demo shorter than
``T_max`` repeats its last frame (the kinematic baseline pads the same way). Hand ``h`` of a
bimanual bank is ("right", "left")[h]; a single-hand bank holds the demo's own side.

The float fields are views into one packed ``[D, T_max, H, F]`` table, so that the env gathers every
reference quantity of a frame with one indexing op (:meth:`DemoBank.rows`) and slices fields out of the
row (:meth:`DemoBank.field`) instead of gathering each field separately.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..retarget.kinematics import HAND_BODIES, HUMAN_KEYPOINT, KEYPOINT_FRAMES, hand_kinematics
from ..retarget.process import ProcessedDemo
from ..sim import geometry as G

# the packed float fields, in table order
PACKED_FIELDS = ("wrist_pos", "wrist_quat", "wrist_linvel", "wrist_angvel", "q", "dq", "tips", "bodies", "body_vel",
                 "tip_distance", "f_human", "obj_pos", "obj_quat", "obj_linvel", "obj_angvel")


@dataclass
class DemoBank:
    ids: list[str]
    sides: tuple[str, ...]
    length: torch.Tensor  # [D] frames
    wrist_pos: torch.Tensor  # [D, T, H, 3]
    wrist_quat: torch.Tensor  # [D, T, H, 4]
    wrist_linvel: torch.Tensor
    wrist_angvel: torch.Tensor
    q: torch.Tensor  # [D, T, H, 12] the reference posture
    dq: torch.Tensor
    q_cmd: torch.Tensor  # [D, T, H, 12] the command reference the replay bases send (retarget/depth.py)
    tips: torch.Tensor  # [D, T, H, 5, 3]
    bodies: torch.Tensor  # [D, T, H, 17, 3] the robot reference's HAND_BODIES
    body_vel: torch.Tensor  # [D, T, H, 17, 3]
    tip_distance: torch.Tensor  # [D, T, H, 5]
    f_human: torch.Tensor  # [D, T, H, 5]
    contact: torch.Tensor  # [D, T, H, 5] bool
    obj_pos: torch.Tensor  # [D, T, H, 3] object of each hand
    obj_quat: torch.Tensor
    obj_linvel: torch.Tensor
    obj_angvel: torch.Tensor
    bps: torch.Tensor  # [D, H, 128]
    obj_names: list[list[str]]  # [D][H]
    all_objects: list[str]  # every object any demo of the bank uses (sorted)
    demo_objects: list[dict]  # [D] name -> (pos [T, 3], quat [T, 4]) of every object in the demo
    obj_mass: dict
    obj_mesh: dict  # name -> absolute mesh path
    obj_friction: dict = field(default_factory=dict)  # name -> the manifest's friction (None: not given)
    human_bodies: torch.Tensor | None = None  # [D, T, H, 17, 3] the human keypoint of each HAND_BODIES body
    human_tips: torch.Tensor | None = None  # [D, T, H, 5, 3] the human fingertips
    packed: torch.Tensor | None = None  # [D, T, H, F]: every PACKED_FIELDS field (they are views of it)
    layout: dict | None = None  # field -> (start, stop, per-hand shape)

    def __post_init__(self):
        if self.packed is not None:
            return
        lead = self.wrist_pos.shape[:3]
        tails = {k: tuple(getattr(self, k).shape[3:]) for k in PACKED_FIELDS}
        flat = [getattr(self, k).reshape(*lead, -1) for k in PACKED_FIELDS]
        self.packed = torch.cat(flat, -1).contiguous()
        self.layout, a = {}, 0
        for k, x in zip(PACKED_FIELDS, flat):
            self.layout[k] = (a, a + x.shape[-1], tails[k])
            a += x.shape[-1]
        for k in PACKED_FIELDS:
            setattr(self, k, self.field(self.packed, k))

    def to(self, device) -> DemoBank:
        """The bank with every tensor on ``device`` (itself when they are there already); the packed fields
        stay views of the one moved table."""
        dev = torch.device(device)
        if self.packed.device == dev:
            return self
        moved = {f.name: getattr(self, f.name).to(dev) for f in dataclasses.fields(self)
                 if f.name not in PACKED_FIELDS and isinstance(getattr(self, f.name), torch.Tensor)}
        out = dataclasses.replace(self, **moved)
        for k in PACKED_FIELDS:
            setattr(out, k, out.field(out.packed, k))
        return out

    def rows(self, demo: torch.Tensor, frame: torch.Tensor, offset: int = 0) -> torch.Tensor:
        """Packed reference rows of each demo at frame + offset (clamped to its last frame), [M, H, F]."""
        return self.packed[demo, torch.minimum(frame + offset, self.length[demo] - 1)]

    def field(self, rows: torch.Tensor, name: str) -> torch.Tensor:
        """Field ``name`` of packed rows ``[..., H, F]`` as a view ``[..., H, *shape]``."""
        a, b, tail = self.layout[name]
        return rows[..., a:b].unflatten(-1, tail) if len(tail) > 1 else rows[..., a:b]

    @property
    def num_demos(self) -> int:
        return len(self.ids)

    @property
    def max_len(self) -> int:
        return int(self.length.max())

    def at(self, name: str, demo: torch.Tensor, frame: torch.Tensor, offset: int = 0) -> torch.Tensor:
        """Field ``name`` of each demo at frame + offset, clamped to that demo's last frame, [M, H, ...]."""
        return getattr(self, name)[demo, torch.minimum(frame + offset, self.length[demo] - 1)]


def _pad(x: np.ndarray, t: int) -> np.ndarray:
    if len(x) >= t:
        return x[:t]
    return np.concatenate([x, np.repeat(x[-1:], t - len(x), 0)], 0)


def build_bank(demos: list[ProcessedDemo], sides: tuple[str, ...], joint_order: list[str], mesh_root=".") -> DemoBank:
    """Stack demos holding every hand in ``sides``; mesh paths are resolved against ``mesh_root``."""
    if not demos:
        raise ValueError("build_bank: no demonstrations")
    t_max = max(d.num_frames for d in demos)
    fields = {k: [] for k in ("wrist_pos", "wrist_quat", "wrist_linvel", "wrist_angvel", "q", "dq", "tips",
                              "bodies", "body_vel", "tip_distance", "f_human", "contact", "obj_pos", "obj_quat",
                              "obj_linvel", "obj_angvel", "human_bodies", "human_tips", "q_cmd")}
    bps, names, demo_objects, mass, mesh = [], [], [], {}, {}
    human_idx = [HUMAN_KEYPOINT[b] for b in HAND_BODIES]
    for d in demos:
        hand_sides = sides
        missing = [s for s in sides if s not in d.hands]
        if missing:
            raise ValueError(f"build_bank: demo {d.sequence_id} has no {missing} hand")
        perm = [d.joint_names.index(j) for j in joint_order]
        per = {k: [] for k in fields}
        b, nm = [], []
        for s in hand_sides:
            h = d.hands[s]
            o = d.objects[h.object]
            if h.human_keypoints is None:
                raise ValueError(f"build_bank: demo {d.sequence_id} ({s} hand) carries no human keypoints")
            bodies = hand_bodies(d, s)
            vals = {"wrist_pos": h.wrist_pos, "wrist_quat": h.wrist_quat, "wrist_linvel": h.wrist_linvel,
                    "wrist_angvel": h.wrist_angvel, "q": h.q[:, perm], "dq": h.dq[:, perm], "tips": h.tips,
                    "bodies": bodies, "body_vel": np.gradient(bodies, 1.0 / d.rate_hz, axis=0),
                    "tip_distance": h.tip_distance, "f_human": h.f_human, "contact": h.contact,
                    "obj_pos": o.pos, "obj_quat": o.quat, "obj_linvel": o.linvel, "obj_angvel": o.angvel,
                    "human_bodies": h.human_keypoints[:, human_idx], "human_tips": h.human_tips,
                    "q_cmd": (h.q if h.q_cmd is None else h.q_cmd)[:, perm]}
            for k, v in vals.items():
                per[k].append(_pad(np.asarray(v), t_max))
            b.append(o.bps)
            nm.append(h.object)
        for k in fields:
            fields[k].append(np.stack(per[k], 1))
        bps.append(np.stack(b))
        names.append(nm)
        demo_objects.append({n: (_pad(o.pos, t_max), _pad(o.quat, t_max)) for n, o in d.objects.items()})
        for n, o in d.objects.items():
            mass[n], mesh[n] = o.mass, str(Path(mesh_root) / o.mesh)
    tens = {k: torch.as_tensor(np.stack(v), dtype=torch.bool if k == "contact" else torch.float32)
            for k, v in fields.items()}
    all_objects = sorted({n for od in demo_objects for n in od})
    return DemoBank([d.sequence_id for d in demos], tuple(sides),
                    torch.tensor([d.num_frames for d in demos]), bps=torch.as_tensor(np.stack(bps)),
                    obj_names=names, all_objects=all_objects, demo_objects=demo_objects, obj_mass=mass,
                    obj_mesh=mesh, **tens)


def hand_bodies(d: ProcessedDemo, side: str) -> np.ndarray:
    """The reference's :data:`HAND_BODIES` positions [T, 17, 3]: the keypoint-mapped frames retargeting
    stored, and forward kinematics of its joints for the others."""
    h = d.hands[side]
    cached = [KEYPOINT_FRAMES[k] for k in sorted(KEYPOINT_FRAMES)]
    missing = [b for b in HAND_BODIES if b not in cached]
    kin = hand_kinematics(side)
    if list(kin.joint_names) != list(d.joint_names):
        raise ValueError(f"demo {d.sequence_id}: joint order {d.joint_names} is not the kinematic chain's")
    t = lambda a: torch.as_tensor(np.asarray(a), dtype=kin.dtype)
    with torch.no_grad():
        extra = kin.frame_positions(t(h.q), t(h.wrist_pos), t(G.to_matrix(h.wrist_quat)), missing).double().numpy()
    have = {b: h.bodies[:, cached.index(b)] for b in HAND_BODIES if b in cached}
    have.update({b: extra[:, i] for i, b in enumerate(missing)})
    return np.stack([have[b] for b in HAND_BODIES], 1)

"""Processed demonstrations: what the env tracks, on the 60 Hz control clock, cached on disk.

Per hand: robot wrist pose and velocities, 12 joint targets and velocities, reference fingertip and
body positions, human fingertip positions and fingertip-to-object distances, F_human [T, 5] and
contact flags. Per object: 6D trajectory, velocities, and its BPS shape code. The cache key is the
SHA-256 of the sequence file, the calibration file(s), the retargeting config and the code version;
entries are written atomically.
"""

from __future__ import annotations

import json
import logging
import os
import time
from concurrent.futures import as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import trimesh
from scipy.ndimage import gaussian_filter1d

from ..sim import geometry as G
from ..data.dataset import TactiDexDataset
from ..data.format import Sequence
from ..io import atomic_path
from ..timing import phase
from ..workers import process_pool
from .cache import cache_key, cache_path, uncached, writable_cache
from .geometry import bps_code, object_sdf
from .depth import command_reference
from .grasp import Contacts, feasibility, human_contacts
from .kinematics import TIP_KEYPOINTS, hand_kinematics
from .retarget import (
    HandSolution,
    RetargetConfig,
    _t,
    kinematic_retarget,
    scaled_keypoints,
    tactile_refine,
)
from .surface import surface_distances

log = logging.getLogger(__name__)
SMOOTH_SIGMA = 2.0  # frames, the kinematic baseline's Gaussian filter


@dataclass
class ProcessedHand:
    object: str
    wrist_pos: np.ndarray
    wrist_quat: np.ndarray
    wrist_linvel: np.ndarray
    wrist_angvel: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tips: np.ndarray
    bodies: np.ndarray
    human_tips: np.ndarray
    tip_distance: np.ndarray
    f_human: np.ndarray
    contact: np.ndarray
    human_keypoints: np.ndarray | None = None  # [T, 21, 3] the human's keypoints as fitted (scaled about the wrist)
    q_cmd: np.ndarray | None = None  # [T, 12] the command reference (:mod:`.depth`); derived on load, not cached


@dataclass
class ProcessedObject:
    pos: np.ndarray
    quat: np.ndarray
    linvel: np.ndarray
    angvel: np.ndarray
    bps: np.ndarray
    mass: float
    mesh: str


@dataclass
class ProcessedDemo:
    sequence_id: str
    task: str
    side: str
    rate_hz: float
    time: np.ndarray
    joint_names: list[str]
    hands: dict[str, ProcessedHand]
    objects: dict[str, ProcessedObject]
    quality: dict = field(default_factory=dict)  # per hand side: retargeting errors before / after refinement
    grasp: dict = field(default_factory=dict)  # per object: :func:`~.grasp.feasibility` before / after refinement

    @property
    def num_frames(self) -> int:
        return len(self.time)

    # -- storage -----------------------------------------------------------------------------
    def save(self, path: Path) -> None:
        arrays = {"time": self.time}
        meta = {"sequence_id": self.sequence_id, "task": self.task, "side": self.side, "rate_hz": self.rate_hz,
                "joint_names": self.joint_names, "quality": self.quality, "grasp": self.grasp, "hands": {}, "objects": {}}
        for s, h in self.hands.items():
            meta["hands"][s] = {"object": h.object}
            for k, v in h.__dict__.items():
                if k not in ("object", "q_cmd") and v is not None:
                    arrays[f"hand/{s}/{k}"] = v
        for n, o in self.objects.items():
            meta["objects"][n] = {"mass": o.mass, "mesh": o.mesh}
            for k in ("pos", "quat", "linvel", "angvel", "bps"):
                arrays[f"object/{n}/{k}"] = getattr(o, k)
        arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
        with atomic_path(Path(path), ".npz") as tmp, open(tmp, "wb") as f:
            np.savez(f, **arrays)

    @classmethod
    def load(cls, path: Path) -> ProcessedDemo:
        with np.load(path) as z:
            meta = json.loads(bytes(z["meta"]).decode())
            quality = meta["quality"]  # entries of b24bd40..0356b5f kept the grasp report in it
            hands = {}
            for s, hm in meta["hands"].items():
                kw = {k.split("/")[-1]: z[k] for k in z.files if k.startswith(f"hand/{s}/")}
                hands[s] = ProcessedHand(object=hm["object"], **kw)
            objects = {n: ProcessedObject(**{k: z[f"object/{n}/{k}"] for k in ("pos", "quat", "linvel", "angvel", "bps")},
                                          mass=om["mass"], mesh=om["mesh"]) for n, om in meta["objects"].items()}
            return cls(meta["sequence_id"], meta["task"], meta["side"], meta["rate_hz"], z["time"],
                       meta["joint_names"], hands, objects, quality, meta.get("grasp", quality.pop("grasp", {})))


# ---------------------------------------------------------------------------------------------

def velocities(pos: np.ndarray, quat: np.ndarray, dt: float):
    lin = gaussian_filter1d(np.gradient(pos, dt, axis=0), SMOOTH_SIGMA, axis=0, mode="nearest")
    dq = G.mul(quat[np.r_[1:len(quat), len(quat) - 1]], G.conj(quat[np.r_[0, 0:len(quat) - 1]]))
    dq = np.where(dq[:, :1] < 0, -dq, dq)
    ang = 2.0 * dq[:, 1:] / (2 * dt)
    ang[0] *= 2.0
    ang[-1] *= 2.0
    return lin, gaussian_filter1d(ang, SMOOTH_SIGMA, axis=0, mode="nearest")


def load_or_process(ds: TactiDexDataset, seq_id: str, cfg: RetargetConfig | None = None) -> tuple[ProcessedDemo, bool]:
    """Returns (demo, from_cache)."""
    cfg = cfg or RetargetConfig()
    seq = ds[seq_id]
    path = cache_path(cache_key(ds, seq_id, cfg, seq))
    if path.is_file():
        try:
            demo = ProcessedDemo.load(path)
        except Exception:  # a damaged entry is recomputed (and atomically replaced)
            log.warning("cache entry %s unreadable; recomputing", path)
        else:
            if any(h.human_keypoints is None for h in demo.hands.values()):
                add_human_keypoints(ds, demo, seq, cfg)  # an entry from before they were stored
                demo.save(path)
            for name, o in demo.objects.items():  # the manifest's mass now (not hashed: no geometry depends on it)
                o.mass = ds.object_mass(name)
            return add_command(demo, cfg), True
    demo = process_sequence(ds, seq_id, cfg, seq)
    demo.save(path)
    return add_command(demo, cfg), False


def add_command(demo: ProcessedDemo, cfg: RetargetConfig) -> ProcessedDemo:
    """Set each hand's command reference ``q_cmd`` (:func:`~.depth.command_reference`)."""
    for h in demo.hands.values():
        h.q_cmd = command_reference(h.q, demo.joint_names, h.f_human, cfg.depth_gain, cfg.depth_max, cfg.force_threshold)
    return demo


def add_human_keypoints(ds: TactiDexDataset, demo: ProcessedDemo, seq: Sequence, cfg: RetargetConfig) -> None:
    """Fill in each hand's ``human_keypoints`` from the aligned sequence (what retargeting fitted)."""
    al = ds.align_sequence(seq, tau=cfg.force_threshold)
    for side, h in demo.hands.items():
        a = al.hands[side]
        h.human_keypoints = scaled_keypoints(a.keypoints, a.wrist_pos, cfg.keypoint_scale)


def _hand_quality(sol: HandSolution, human_tips, active, sdf, o_pos, o_rot, kin, cfg) -> dict:
    err = np.linalg.norm(sol.tips - human_tips, axis=-1)
    with torch.no_grad():
        _, tips, samples = kin.world_points(_t(sol.q), _t(sol.wrist_pos), _t(G.to_matrix(sol.wrist_quat)))
        phi_s, phi_tip = (x.numpy() for x in surface_distances(kin, sdf, tips, samples, o_pos, o_rot))
    pen = max(float(np.max(np.maximum(-phi_tip, 0.0))), float(np.max(np.maximum(-phi_s, 0.0))) if phi_s.size else 0.0)
    near = np.abs(phi_tip) <= cfg.consistency_distance
    consistency = float(near[active].mean()) if active.any() else 1.0
    return {"tip_err_mean_cm": 100 * float(err.mean()), "tip_err_max_cm": 100 * float(err.max()),
            "max_penetration_mm": 1000 * pen, "contact_consistency": consistency}


def process_sequence(ds: TactiDexDataset, seq_id: str, cfg: RetargetConfig | None = None,
                     seq: Sequence | None = None) -> ProcessedDemo:
    cfg = cfg or RetargetConfig()
    seq = seq if seq is not None else ds[seq_id]
    al = ds.align_sequence(seq, tau=cfg.force_threshold)
    dt = 1.0 / al.rate_hz
    objects, sdfs, meshes = {}, {}, {}
    for name, track in al.objects.items():
        mesh_path = ds.object_mesh(name)
        mesh = meshes[name] = trimesh.load(mesh_path, force="mesh")
        sdfs[name] = object_sdf(mesh_path)
        lin, ang = velocities(track.pos, track.quat, dt)
        objects[name] = ProcessedObject(track.pos, track.quat, lin, ang, bps_code(mesh),
                                        ds.object_mass(name), str(ds.objects[name]["mesh"]))
    hands, quality, solved = {}, {}, {}
    joint_names = None
    for side, h in al.hands.items():
        kin = hand_kinematics(side, cfg.collision_model)
        joint_names = list(kin.joint_names)
        human_kp = scaled_keypoints(h.keypoints, h.wrist_pos, cfg.keypoint_scale)
        human_tips = human_kp[:, list(TIP_KEYPOINTS)]
        # the object this hand works with: the nearest to its fingertips while it presses
        dists = {}
        for name, track in al.objects.items():
            local = G.rotate(G.conj(track.quat)[:, None], h.keypoints[:, list(TIP_KEYPOINTS)] - track.pos[:, None])
            dists[name] = sdfs[name].numpy(local)
        pressing = h.f_human > cfg.force_threshold
        obj = min(dists, key=lambda n: float(np.mean(np.where(pressing, dists[n], 0.0))) if pressing.any()
                  else float(dists[n].min()))
        tip_d = dists[obj]
        active = pressing & (tip_d < cfg.contact_distance)
        track = al.objects[obj]
        o_pos, o_rot = _t(track.pos), _t(G.to_matrix(track.quat))
        stage1 = kinematic_retarget(kin, h.keypoints, h.wrist_pos, h.wrist_quat, cfg)
        q_before = _hand_quality(stage1, human_tips, active, sdfs[obj], o_pos, o_rot, kin, cfg)
        human = None
        if kin.pad_index is not None and (cfg.segment_weight > 0 or cfg.transfer_weight > 0):
            human = human_contacts(h.taxel_force, h.keypoints, meshes[obj], track.pos, track.quat,
                                   cfg.force_threshold, cfg.contact_distance, cfg.segment_threshold,
                                   cfg.segment_regions)
        sol = tactile_refine(kin, stage1, h.keypoints, h.wrist_pos, active, sdfs[obj], track.pos, track.quat, cfg,
                             human, h.f_human) if cfg.refine else stage1
        if kin.pad_index is not None:
            solved.setdefault(obj, []).append((Contacts(kin, meshes[obj], sdfs[obj]), {"before": stage1, "after": sol}))
        q_after = _hand_quality(sol, human_tips, active, sdfs[obj], o_pos, o_rot, kin, cfg)
        quality[side] = {"before": q_before, "after": q_after, "object": obj, "active_frames": int(active.any(1).sum())}
        lin, ang = velocities(sol.wrist_pos, sol.wrist_quat, dt)
        dq = gaussian_filter1d(np.gradient(sol.q, dt, axis=0), SMOOTH_SIGMA, axis=0, mode="nearest")
        hands[side] = ProcessedHand(obj, sol.wrist_pos, sol.wrist_quat, lin, ang, sol.q, dq, sol.tips, sol.bodies,
                                    human_tips, tip_d.astype(np.float64), h.f_human, active, human_kp)
    # can the reference grasp (every hand on the object together) balance 1.2x its weight off the table?
    grasp = {}
    for name, sols in solved.items():
        track, com = al.objects[name], np.asarray(meshes[name].center_mass, dtype=np.float64)
        grasp[name] = {stage: feasibility([(c, x[stage].q, x[stage].wrist_pos, x[stage].wrist_quat) for c, x in sols],
                                          track.pos, track.quat, com)
                       for stage in ("before", "after")}
    return ProcessedDemo(seq_id, seq.annotations.task_id, seq.annotations.side, al.rate_hz, al.time,
                         joint_names, hands, objects, quality, grasp)


def _process_worker(root: str, seq_id: str, cfg: dict) -> tuple[str, float]:
    """One sequence in a worker process (see :mod:`tactiskill.workers`); the result lands in the cache."""
    t = time.perf_counter()
    load_or_process(TactiDexDataset(root), seq_id, RetargetConfig(**cfg))
    return seq_id, time.perf_counter() - t


def default_workers() -> int:
    return max(1, min(os.cpu_count() or 1, 4))


def process_missing(ds: TactiDexDataset, ids, cfg: RetargetConfig, workers: int = 1, progress: bool = True
                    ) -> dict[str, float]:
    """Retarget the sequences of ``ids`` not in the cache yet, each cache entry written atomically, in
    ``workers`` processes when more than one is asked for and needed; returns {sequence: seconds}."""
    todo = uncached(ds, ids, cfg)
    if not todo:
        return {}
    with phase("retargeting"):
        return _process(ds, todo, cfg, workers, progress)


def _process(ds: TactiDexDataset, todo: list, cfg: RetargetConfig, workers: int, progress: bool) -> dict[str, float]:
    writable_cache(cache_path("probe").parent)
    workers = min(int(workers), len(todo))
    # longest first (``num_frames``: written by the synthetic generator, optional in the format), so
    # that no long sequence starts last while the other workers idle
    todo.sort(key=lambda sid: -int(ds.entry(sid).get("num_frames", 0)))
    done: dict[str, float] = {}
    t0 = time.perf_counter()

    def report(sid: str, sec: float) -> None:
        done[sid] = sec
        if progress:
            n = len(done)
            eta = (len(todo) - n) * (time.perf_counter() - t0) / n
            print(f"[process] {n}/{len(todo)} {sid} {sec:.1f}s ({max(workers, 1)} worker(s))  ETA {eta:.0f}s",
                  flush=True)

    if workers <= 1:
        for sid in todo:
            t = time.perf_counter()
            load_or_process(ds, sid, cfg)
            report(sid, time.perf_counter() - t)
        return done
    with process_pool(workers) as pool:
        futs = {pool.submit(_process_worker, str(ds.root), sid, cfg.to_dict()): sid for sid in todo}
        for fut in as_completed(futs):
            try:
                report(*fut.result())
            except Exception as exc:
                raise RuntimeError(f"retargeting sequence {futs[fut]!r} of {ds.root} failed: {exc}") from exc
    return done


def process_dataset(ds: TactiDexDataset, cfg: RetargetConfig | None = None, ids=None, progress=True,
                    workers: int = 1):
    """Process (or load from cache) every sequence; yields (demo, from_cache, seconds) in ``ids`` order.

    The sequences missing from the cache are retargeted first (:func:`process_missing`, a progress line
    each); the demos are then read back from the cache."""
    cfg = cfg or RetargetConfig()
    ids = list(ids or ds.ids)
    done = process_missing(ds, ids, cfg, workers, progress)
    for sid in ids:
        t = time.perf_counter()
        demo, _ = load_or_process(ds, sid, cfg)
        yield demo, sid not in done, done.get(sid, time.perf_counter() - t)

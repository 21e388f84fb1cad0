"""Bringing an object into a dataset: ``python -m tactiskill.data add-object root=<dataset> mesh=<file> name=<name>``.

The mesh is loaded and checked (:func:`~tactiskill.sim.objects.load_mesh`: seam-split vertices welded,
open or non-manifold edges reported), scaled to metres, decomposed into convex parts (CoACD, cached),
drawn with its parts to a PNG, dropped on the table in MuJoCo to see that it comes to rest, and only
then written into the dataset: the welded mesh as ``objects/<name>.obj`` (in its own units; the
manifest's ``scale`` takes it to metres) and the manifest entry ``{mesh, mass, scale, friction}``, both
atomically.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import trimesh

from ..io import atomic_path
from ..sim.objects import ObjectSpec, scale_factors, load_mesh, prepare
from ..sim.scene import add_object as add_scene_object
from ..sim.scene import make_world
from .format import DataError, write_manifest


@dataclass
class DropResult:
    settled: bool
    seconds: float
    speed: float  # m/s at the end
    spin: float  # rad/s at the end
    lowest: float  # m, the lowest mesh point above the table top at the end
    tilt_deg: float  # rotation from the drop pose
    drift: float  # m, how far it moved horizontally from where it was dropped
    why: str  # what is wrong when not settled


def drop_test(spec_obj: ObjectSpec, seconds: float = 2.0, timestep: float = 0.002, height: float = 0.02) -> DropResult:
    """Drop the object (lowest point ``height`` above the table) and simulate ``seconds``; settled means
    at rest on the table top: speed < 1 cm/s, spin < 0.2 rad/s, lowest point within 3 mm of the top."""
    prep = prepare(spec_obj)
    z0 = height - float(prep.mesh.vertices[:, 2].min())
    obj = ObjectSpec(**{**spec_obj.__dict__, "pos": (0.0, 0.0, z0)})
    spec = make_world("drop_test", timestep)
    add_scene_object(spec, obj)
    model = spec.compile()
    data = mujoco.MjData(model)
    steps = int(round(seconds / timestep))
    for _ in range(steps):
        mujoco.mj_step(model, data)
        if not np.all(np.isfinite(data.qpos)):
            return DropResult(False, seconds, float("nan"), float("nan"), float("nan"), float("nan"), float("nan"),
                              "the simulation blew up (non-finite state)")
    pos, quat = data.qpos[:3].copy(), data.qpos[3:7].copy()
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    verts = prep.mesh.vertices @ rot.reshape(3, 3).T + pos
    lowest = float(verts[:, 2].min())
    speed, spin = float(np.linalg.norm(data.qvel[:3])), float(np.linalg.norm(data.qvel[3:6]))
    tilt = float(np.degrees(2 * np.arccos(min(1.0, abs(quat[0])))))
    drift = float(np.hypot(pos[0] - obj.pos[0], pos[1] - obj.pos[1]))
    why = []
    if lowest < -0.003:
        why.append(f"it sank {1000 * -lowest:.1f} mm into the table")
    if lowest > 0.003:
        why.append(f"it is {1000 * lowest:.1f} mm above the table (off the table's edge, or still falling)")
    if speed >= 0.01 or spin >= 0.2:
        why.append(f"it still moves ({100 * speed:.1f} cm/s, {spin:.2f} rad/s): it rolls, rocks or slides")
    return DropResult(not why, seconds, speed, spin, lowest, tilt, drift, "; ".join(why))


def preview(mesh, hulls, path: Path, title: str) -> Path:
    """A PNG of the mesh (left) and its convex parts, one colour each (right)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = plt.figure(figsize=(10, 5))
    lo, hi = mesh.bounds
    centre, half = (lo + hi) / 2, float((hi - lo).max()) / 2
    colours = plt.cm.tab20(np.linspace(0, 1, max(len(hulls), 2)))
    for k, (label, parts) in enumerate((("mesh", [(mesh.vertices, mesh.faces)]), (f"{len(hulls)} convex parts", hulls))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        for j, (v, f) in enumerate(parts):
            c = (0.75, 0.75, 0.78, 1.0) if k == 0 else colours[j % len(colours)]
            ax.add_collection3d(Poly3DCollection(np.asarray(v)[np.asarray(f)], facecolor=c, edgecolor=(0, 0, 0, 0.15),
                                                 linewidth=0.2))
        for axis, set_lim in zip(range(3), (ax.set_xlim, ax.set_ylim, ax.set_zlim)):
            set_lim(centre[axis] - half, centre[axis] + half)
        ax.set_box_aspect((1, 1, 1))
        ax.set_title(label)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
    fig.suptitle(title, fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path, ".png") as tmp:
        fig.savefig(tmp, format="png", dpi=90)
    plt.close(fig)
    return path


def add_object(root: Path, mesh: Path, name: str, scale=1.0, mass: float | None = None, density: float | None = None,
               friction: float | None = None, preview_path: Path | None = None) -> dict:
    """Check, decompose, preview and drop-test ``mesh``, then add it to the dataset at ``root`` as ``name``
    (see the module docstring). Raises :class:`DataError` or :class:`~tactiskill.sim.objects.MeshError`
    naming what is wrong; the dataset is only written once every check passed."""
    root, mesh = Path(root), Path(mesh)
    manifest_path = root / "manifest.json"
    if not manifest_path.is_file():
        raise DataError(f"{manifest_path}: dataset manifest does not exist")
    manifest = json.loads(manifest_path.read_text())
    if not name or not name.replace("_", "").replace("-", "").isalnum():
        raise DataError(f"add-object: name={name!r}: use letters, digits, '_' and '-'")
    if name in manifest.get("objects", {}):
        raise DataError(f"{manifest_path}: object {name!r} exists already")
    if (mass is None) == (density is None):
        raise DataError("add-object: give exactly one of mass=<kg> or density=<kg/m^3>")
    factors = scale_factors(scale, str(mesh))
    unit = load_mesh(mesh, 1.0, label=str(mesh))  # welded, checked, in the file's own units
    scaled = load_mesh(unit, factors, label=f"{mesh} at scale {scale}")
    kg = float(mass) if mass is not None else float(density) * float(scaled.volume)
    if not (np.isfinite(kg) and kg > 0):
        raise DataError(f"add-object: mass must be finite and > 0, got {kg!r}")
    mu = 1.0 if friction is None else float(friction)
    if not (np.isfinite(mu) and mu >= 0):
        raise DataError(f"add-object: friction must be finite and >= 0, got {friction!r}")
    spec = ObjectSpec(name, scaled, mass=kg, friction=mu)
    prep = prepare(spec)
    drop = drop_test(spec)
    ext = 1000 * (scaled.bounds[1] - scaled.bounds[0])
    title = (f"{name}: {ext[0]:.0f} x {ext[1]:.0f} x {ext[2]:.0f} mm, {1e6 * scaled.volume:.1f} cm³, {1000 * kg:.0f} g; "
             f"drop test: {'settled' if drop.settled else 'NOT settled: ' + drop.why}")
    png = preview(scaled, prep.hulls, Path(preview_path or root / "objects" / f"{name}_preview.png"), title)
    report = {"name": name, "extent_mm": [float(x) for x in ext], "volume_cm3": float(1e6 * scaled.volume),
              "mass_kg": kg, "convex_parts": len(prep.hulls), "preview": str(png), "drop": drop.__dict__}
    if not drop.settled:
        raise DataError(f"add-object: {name!r} does not come to rest on the table ({drop.why}); nothing written. "
                        f"Preview: {png}")
    out = root / "objects" / f"{name}.obj"
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out, ".obj") as tmp:  # geometry only: no material files that another object's would overwrite
        trimesh.Trimesh(unit.vertices, unit.faces, process=False).export(tmp, file_type="obj")
    entry = {"mesh": f"objects/{name}.obj", "mass": kg, "friction": mu,
             "scale": float(factors[0]) if np.all(factors == factors[0]) else [float(f) for f in factors]}
    manifest.setdefault("objects", {})[name] = entry
    write_manifest(root, manifest)
    report["entry"] = entry
    return report

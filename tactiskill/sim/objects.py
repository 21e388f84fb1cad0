"""Object meshes for the simulator: loading, validation, convex decomposition with a disk cache.

MuJoCo collides with the convex hull of each mesh geom, so a concave object is split into convex
parts (CoACD) once and cached under ``$TACTISKILL_CACHE`` (default ``~/.cache/tactiskill``) keyed by
the SHA-256 of the scaled mesh and the decomposition settings. Mass properties come from the
original (watertight) mesh, so they are exact whatever the decomposition.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from ..io import atomic_path


def cache_dir() -> Path:
    return Path(os.environ.get("TACTISKILL_CACHE", Path.home() / ".cache" / "tactiskill"))


class MeshError(ValueError):
    """A mesh that cannot be simulated (names the file or object)."""


@dataclass
class ObjectSpec:
    """One rigid object: a triangle mesh plus its physical properties.

    ``mesh`` is a path (any format trimesh reads) or a ``trimesh.Trimesh``. Give either ``mass`` (kg)
    or ``density`` (kg/m³). ``scale`` multiplies the mesh coordinates (mesh units to metres).
    """

    name: str
    mesh: str | Path | trimesh.Trimesh
    mass: float | None = None
    density: float | None = None
    scale: float = 1.0
    friction: float = 1.0
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    free: bool = True
    rgba: tuple[float, float, float, float] = (0.85, 0.55, 0.2, 1.0)
    max_hull_vertices: int = 32
    decompose: bool | None = None  # None: decompose when the mesh is not convex
    coacd_threshold: float = 0.05
    extra: dict = field(default_factory=dict)


@dataclass
class PreparedMesh:
    mesh: trimesh.Trimesh
    hulls: list[tuple[np.ndarray, np.ndarray]]  # (vertices, faces) per convex part
    mass: float
    com: np.ndarray
    inertia: np.ndarray  # 3x3 about the COM, mesh frame


def load_mesh(src: str | Path | trimesh.Trimesh, scale=1.0, label: str | None = None) -> trimesh.Trimesh:
    """Load and validate a triangle mesh (OBJ, STL, PLY, GLB: whatever trimesh reads), scaled by ``scale`` (one
    number, or three per axis); raise :class:`MeshError` naming the source and what is wrong on failure."""
    where = label or (str(src) if not isinstance(src, trimesh.Trimesh) else "<in-memory mesh>")
    if isinstance(src, trimesh.Trimesh):
        mesh = src.copy()
    else:
        path = Path(src)
        if not path.is_file():
            raise MeshError(f"{where}: mesh file {path} does not exist")
        try:
            mesh = trimesh.load(path, force="mesh", process=True)
        except Exception as exc:  # trimesh raises many types for corrupt files
            raise MeshError(f"{where}: mesh does not load ({type(exc).__name__}: {exc})") from exc
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise MeshError(f"{where}: file holds no triangles")
    if not np.all(np.isfinite(mesh.vertices)):
        raise MeshError(f"{where}: vertices contain NaN or inf")
    factors = scale_factors(scale, where)
    if np.all(factors == factors[0]):
        mesh.apply_scale(float(factors[0]))
    else:
        mesh.apply_transform(np.diag([*factors, 1.0]))
    if not mesh.is_watertight:  # textured scans split vertices at UV seams and normal creases: weld them first
        mesh.merge_vertices(merge_tex=True, merge_norm=True)
    if not mesh.is_watertight:
        raise MeshError(f"{where}: mesh is not watertight ({_defects(mesh)}); close the holes (e.g. trimesh's "
                        f"fill_holes, or a remesh in MeshLab/Blender) before simulating")
    if mesh.volume <= 1e-12:
        raise MeshError(f"{where}: mesh has zero (or negative) volume {mesh.volume:.3e} m^3")
    return mesh


def scale_factors(scale, where: str) -> np.ndarray:
    """[3] positive finite per-axis factors from one number or three."""
    factors = np.broadcast_to(np.asarray(scale, dtype=float), (3,)) if np.ndim(scale) <= 1 else None
    if factors is None or not (np.all(np.isfinite(factors)) and np.all(factors > 0)):
        raise MeshError(f"{where}: scale must be positive and finite (one number or three, per axis), got {scale}")
    return factors


def scaled_mesh_file(path: str | Path, scale, label: str | None = None) -> Path:
    """``path`` itself at scale 1; otherwise a copy scaled by ``scale`` (one number or three) and welded as
    :func:`load_mesh` does, written once to the cache (atomically, keyed by the file's bytes and the
    scale), so that everything that loads a mesh by path (retargeting, SDF, simulator, plots) sees the
    object at its manifest size."""
    factors = scale_factors(scale, label or str(path))
    if np.all(factors == 1.0):
        return Path(path)
    if not Path(path).is_file():
        load_mesh(path, scale, label)  # raises the MeshError that names the missing file
    h = hashlib.sha256(Path(path).read_bytes())
    h.update(json.dumps([float(f) for f in factors]).encode())
    out = cache_dir() / "meshes" / f"{h.hexdigest()[:24]}.obj"
    if not out.is_file():
        mesh = load_mesh(path, scale, label)
        with atomic_path(out) as tmp:
            mesh.export(tmp, file_type="obj")
    return out


def _defects(mesh: trimesh.Trimesh) -> str:
    """What keeps a mesh from being closed: edges used by one face (open), by more than two (non-manifold),
    and faces of zero area (degenerate)."""
    _, counts = np.unique(mesh.edges_sorted, axis=0, return_counts=True)
    degenerate = int((mesh.area_faces <= 1e-14).sum())
    return (f"{int((counts == 1).sum())} open edges, {int((counts > 2).sum())} non-manifold edges, "
            f"{degenerate} degenerate faces")


def _mesh_key(mesh: trimesh.Trimesh, threshold: float, max_hull: int) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    h.update(json.dumps({"coacd_threshold": threshold, "max_hull": max_hull, "v": 1}).encode())
    return h.hexdigest()[:24]


def _atomic_savez(path: Path, **arrays) -> None:
    with atomic_path(path) as tmp, open(tmp, "wb") as f:  # a file object: savez would append ".npz" to a path
        np.savez(f, **arrays)


def convex_parts(mesh: trimesh.Trimesh, threshold: float = 0.05, max_hull: int = 32) -> list[tuple[np.ndarray, np.ndarray]]:
    """CoACD decomposition of ``mesh``, cached on disk by content hash."""
    path = cache_dir() / "coacd" / f"{_mesh_key(mesh, threshold, max_hull)}.npz"
    if path.is_file():
        try:
            with np.load(path) as z:
                n = int(z["n"])
                return [(z[f"v{i}"], z[f"f{i}"]) for i in range(n)]
        except Exception:
            path.unlink(missing_ok=True)  # a corrupt cache entry is recomputed
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(mesh.vertices, mesh.faces), threshold=threshold,
                            max_convex_hull=-1, max_ch_vertex=max_hull, seed=0)
    hulls = [(np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)) for v, f in parts]
    arrays = {"n": np.array(len(hulls))}
    for i, (v, f) in enumerate(hulls):
        arrays[f"v{i}"], arrays[f"f{i}"] = v, f
    _atomic_savez(path, **arrays)
    return hulls


def prepare(obj: ObjectSpec) -> PreparedMesh:
    """Validate an object's mesh, decompose it if concave, and compute its mass properties."""
    mesh = load_mesh(obj.mesh, obj.scale, label=f"object {obj.name!r} ({_src_name(obj.mesh)})")
    if (obj.mass is None) == (obj.density is None):
        raise MeshError(f"object {obj.name!r}: give exactly one of mass or density")
    density = obj.density if obj.density is not None else obj.mass / mesh.volume
    if not np.isfinite(density) or density <= 0:
        raise MeshError(f"object {obj.name!r}: mass/density must be positive")
    decompose = (not mesh.is_convex) if obj.decompose is None else obj.decompose
    if decompose:
        hulls = convex_parts(mesh, obj.coacd_threshold, obj.max_hull_vertices)
    else:
        hulls = [(np.asarray(mesh.vertices), np.asarray(mesh.faces))]
    mass = density * mesh.volume
    return PreparedMesh(mesh, hulls, float(mass), np.asarray(mesh.center_mass),
                        np.asarray(mesh.moment_inertia) * density)


def _src_name(src) -> str:
    return "<in-memory mesh>" if isinstance(src, trimesh.Trimesh) else str(src)

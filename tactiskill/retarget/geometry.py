"""Object geometry for retargeting: a cached signed-distance grid and the BPS shape code.

``ObjectSDF`` samples ``phi(x)`` (m, **positive outside**, negative inside) on a regular grid over the
mesh bounds plus a margin, from trimesh's exact signed distance, and interpolates it trilinearly
(differentiably, in torch) at query points given in the object frame. Outside the grid it falls back
to the distance to the grid box plus the boundary value, which keeps gradients pointing inward.

``bps_code`` is the basis point set encoding (Prokudin et al. 2019) used by the kinematic baseline:
128 fixed points drawn uniformly in a ball of radius 0.2 m (seeded), each feature the distance from
the point to the nearest of 2048 points sampled on the object's surface, in the object frame.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache

import numpy as np
import torch
import trimesh

from ..io import atomic_path
from ..sim.objects import cache_dir

BPS_POINTS = 128
BPS_RADIUS = 0.2


def _mesh_hash(mesh: trimesh.Trimesh, *extra) -> str:
    h = hashlib.sha256(np.ascontiguousarray(mesh.vertices, np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, np.int64).tobytes())
    h.update(repr(extra).encode())
    return h.hexdigest()[:20]


class ObjectSDF:
    def __init__(self, mesh: trimesh.Trimesh, resolution: float = 0.0025, margin: float = 0.02):
        self.mesh = mesh
        key = _mesh_hash(mesh, resolution, margin)
        path = cache_dir() / "sdf" / f"{key}.npz"
        grid = None
        if path.is_file():
            try:
                with np.load(path) as z:
                    self.lo, self.res, grid = z["lo"], float(z["res"]), z["grid"]
            except (OSError, ValueError, EOFError, KeyError):
                grid = None  # a damaged cache entry is recomputed and atomically replaced
        if grid is None:
            lo = mesh.bounds[0] - margin
            hi = mesh.bounds[1] + margin
            n = np.ceil((hi - lo) / resolution).astype(int) + 1
            axes = [lo[i] + resolution * np.arange(n[i]) for i in range(3)]
            pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
            grid = -trimesh.proximity.signed_distance(mesh, pts).reshape(n)  # trimesh: + inside
            self.lo, self.res = lo, resolution
            with atomic_path(path, ".npz") as tmp, open(tmp, "wb") as f:
                np.savez(f, lo=lo, res=resolution, grid=grid)
        self.grid = torch.tensor(grid, dtype=torch.float32)
        self.shape = torch.tensor(self.grid.shape, dtype=torch.float32)
        self.lo_t = torch.tensor(self.lo, dtype=torch.float32)

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        """phi at points x [..., 3] (object frame, m)."""
        u = (x - self.lo_t) / self.res
        hi = self.shape - 1
        uc = torch.minimum(torch.clamp(u, min=0.0), hi)
        outside = torch.linalg.norm((u - uc) * self.res, dim=-1)
        i0 = torch.clamp(torch.floor(uc), max=hi - 1).long()
        f = uc - i0
        g = self.grid
        val = 0.0
        for dx in (0, 1):
            for dy in (0, 1):
                for dz in (0, 1):
                    w = ((f[..., 0] if dx else 1 - f[..., 0]) * (f[..., 1] if dy else 1 - f[..., 1])
                         * (f[..., 2] if dz else 1 - f[..., 2]))
                    val = val + w * g[i0[..., 0] + dx, i0[..., 1] + dy, i0[..., 2] + dz]
        return val + outside

    def numpy(self, x: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return self(torch.as_tensor(x, dtype=torch.float32)).numpy()


@lru_cache(maxsize=64)
def _sdf_for(path: str) -> ObjectSDF:
    return ObjectSDF(trimesh.load(path, force="mesh"))


def object_sdf(mesh_path) -> ObjectSDF:
    return _sdf_for(str(mesh_path))


def bps_basis(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(BPS_POINTS, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    r = BPS_RADIUS * rng.uniform(0, 1, BPS_POINTS) ** (1 / 3)
    return d * r[:, None]


def bps_code(mesh: trimesh.Trimesh, seed: int = 0) -> np.ndarray:
    """[128] float32 distances (m) from the fixed basis to the object's surface (object frame)."""
    pts, _ = trimesh.sample.sample_surface(mesh, 2048, seed=seed)
    basis = bps_basis(seed)
    d = np.linalg.norm(basis[:, None] - pts[None], axis=-1).min(1)
    return d.astype(np.float32)

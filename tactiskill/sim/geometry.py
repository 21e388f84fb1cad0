"""Quaternion helpers (wxyz, unit quaternions, broadcasting over leading dims): numpy functions first
(``mul``, ``rotate``, ...), then their torch counterparts for the batched env (``quat_mul``, ``quat_rotate``, ...)."""

from __future__ import annotations

import functools

import numpy as np
import torch


def normalize(q: np.ndarray) -> np.ndarray:
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], -1)


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` [..., 3] by ``q`` [..., 4]."""
    w, xyz = q[..., :1], q[..., 1:]
    t = 2.0 * np.cross(xyz, v)
    return v + w * t + np.cross(xyz, t)


def angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle between orientations, 2·acos(|<a, b>|), in radians."""
    d = np.clip(np.abs(np.sum(a * b, axis=-1)), 0.0, 1.0)
    return 2.0 * np.arccos(d)


def slerp(q0: np.ndarray, q1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Spherical interpolation from q0 to q1 by fraction ``w`` [...], shortest path."""
    d = np.sum(q0 * q1, axis=-1)
    q1 = np.where(d[..., None] < 0, -q1, q1)
    d = np.abs(d)
    w = np.asarray(w)[..., None]
    theta = np.arccos(np.clip(d, -1.0, 1.0))[..., None]
    s = np.sin(theta)
    small = s < 1e-6
    s_safe = np.where(small, 1.0, s)
    a = np.where(small, 1.0 - w, np.sin((1.0 - w) * theta) / s_safe)
    b = np.where(small, w, np.sin(w * theta) / s_safe)
    return normalize(a * q0 + b * q1)


def from_matrix(m: np.ndarray) -> np.ndarray:
    """Rotation matrices [..., 3, 3] to wxyz quaternions (w >= 0)."""
    m = np.asarray(m, dtype=float)
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    cands = np.stack([
        np.stack([1 + tr, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1),
        np.stack([m[..., 2, 1] - m[..., 1, 2], 1 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2],
                  m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0]], -1),
        np.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0],
                  1 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2], m[..., 1, 2] + m[..., 2, 1]], -1),
        np.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1],
                  1 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2]], -1),
    ], -2)
    diag = np.stack([tr, m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]], -1)
    best = np.argmax(diag, axis=-1)
    q = np.take_along_axis(cands, best[..., None, None], axis=-2)[..., 0, :]
    q = normalize(q)
    return np.where(q[..., :1] < 0, -q, q)


def to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def from_axis_angle(axis: np.ndarray, theta: np.ndarray) -> np.ndarray:
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    half = 0.5 * np.asarray(theta, dtype=float)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], -1)


# -- torch (the env's per-step maths) ------------------------------------------------------
_CONJ = torch.tensor([1.0, -1.0, -1.0, -1.0])


def _hamilton_table() -> torch.Tensor:
    """[4, 16] table T with (a ⊗ b)_i = Σ_k (a @ T)[4 i + k] b_k (the Hamilton product, w first)."""
    t = torch.zeros(4, 4, 4)  # [j (a), i (out), k (b)]
    for i, terms in enumerate((((0, 0, 1), (1, 1, -1), (2, 2, -1), (3, 3, -1)),
                               ((0, 1, 1), (1, 0, 1), (2, 3, 1), (3, 2, -1)),
                               ((0, 2, 1), (1, 3, -1), (2, 0, 1), (3, 1, 1)),
                               ((0, 3, 1), (1, 2, 1), (2, 1, -1), (3, 0, 1)))):
        for j, k, sign in terms:
            t[j, i, k] = sign
    return t.reshape(4, 16)


_HAMILTON = _hamilton_table()


@functools.cache
def _constant(name: str, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """A module constant in the dtype and on the device of the env's tensors (made there once)."""
    return {"conj": _CONJ, "hamilton": _HAMILTON}[name].to(dtype=dtype, device=device)


def quat_conj(q):
    return q * _constant("conj", q.dtype, q.device)


def quat_mul(a, b):
    """Hamilton product a ⊗ b (w, x, y, z), as two small matmuls (a few ops instead of ~25)."""
    left = (a @ _constant("hamilton", a.dtype, a.device)).unflatten(-1, (4, 4))  # the left-multiplication matrix of a
    return (left @ b.unsqueeze(-1)).squeeze(-1)


def quat_from_rotvec(v):
    """Unit quaternion of rotation vector v: (cos θ/2, v sin(θ/2)/θ), with sin(θ/2)/θ = sinc(θ/2π)/2."""
    theta = torch.linalg.norm(v, dim=-1, keepdim=True)
    return torch.cat([torch.cos(0.5 * theta), v * (0.5 * torch.sinc(theta * (0.5 / np.pi)))], -1)


def quat_rotate(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate vectors ``v`` [..., 3] by ``q`` [..., 4] (torch)."""
    w, xyz = q[..., :1], q[..., 1:]
    t = 2.0 * torch.cross(xyz, v, dim=-1)
    return v + w * t + torch.cross(xyz, t, dim=-1)

"""Registered, unweighted reward kernels.

Each kernel takes the reward context (a mapping of simulated and reference quantities, hands along
dim 1, see ``HandObjectTrackingEnv._reward_context``) and keyword parameters from YAML, and returns a
finite ``[N]`` tensor: the per-hand value summed over hands (bimanual sums right and left, as the
kinematic baseline does). Kernels never see their weight. Distances in m, angles in rad, forces in N.

Errors several kernels (and the env's failure rules) share, such as the per-fingertip distance, go
through :func:`error`, which a :class:`RewardContext` memoises for the step; on any other mapping it
just computes.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import torch

from ..retarget.kinematics import HAND_BODIES, LEVEL1, LEVEL2
from ..sim.inspire import FINGERS
from . import tactile

KERNELS: dict[str, Callable] = {}
TACTILE_KERNELS = ("guidance", "alignment", "safety", "safety_penalty")  # the kernels that read F_human
FINGER_INDEX = {f: i for i, f in enumerate(FINGERS)}


def register(name: str):
    def deco(fn):
        if name in KERNELS:
            raise ValueError(f"reward kernel {name!r} registered twice")
        KERNELS[name] = fn
        return fn
    return deco


def exp_kernel(name: str):
    """Register ``Σ_hands exp(-k·e)`` for an error function ``e(ctx, **params) -> [N, H]`` (the baseline's
    kinematic terms). The registered kernel takes ``k`` plus the error's params; its ``error`` attribute
    lets the composer batch the exponentials of all such terms into a few tensor ops."""
    def deco(err):
        def kernel(ctx, k: float, **params):
            return torch.exp(-k * err(ctx, **params)).sum(-1)
        kernel.__name__, kernel.__doc__, kernel.error = err.__name__, err.__doc__, err
        return register(name)(kernel)
    return deco


def _angle(a, b):
    return 2.0 * torch.arccos(torch.clamp((a * b).sum(-1).abs(), max=1.0))


class RewardContext(dict):
    """The env's per-step reward context: a dict whose :func:`error` results are memoised (one step's
    context is built fresh and never mutated, so the cache cannot go stale)."""

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self.memo: dict = {}


_ERRORS = {"dist": lambda x, r: torch.linalg.norm(x - r, dim=-1), "angle": _angle,
           "mae": lambda x, r: (x - r).abs().mean(-1)}


def error(ctx, name: str, kind: str = "dist") -> torch.Tensor:
    """``kind`` error between context entry ``name`` and its ``ref_`` twin: ``dist`` = Euclidean norm over
    the last dim, ``angle`` = quaternion rotation angle (rad), ``mae`` = mean absolute difference."""
    memo = getattr(ctx, "memo", None)
    if memo is None:
        return _ERRORS[kind](ctx[name], ctx[f"ref_{name}"])
    key = (kind, name)
    if key not in memo:
        memo[key] = _ERRORS[kind](ctx[name], ctx[f"ref_{name}"])
    return memo[key]


def _hsum(x: torch.Tensor) -> torch.Tensor:
    return x.sum(-1)


@exp_kernel("wrist_pos")
def wrist_pos(ctx):
    """exp(-k·||p_wrist - p_ref||); range (0, 1] per hand."""
    return error(ctx, "wrist_pos")


@exp_kernel("wrist_rot")
def wrist_rot(ctx):
    """exp(-k·θ), θ the wrist rotation error angle (rad)."""
    return error(ctx, "wrist_quat", "angle")


@exp_kernel("fingertip")
def fingertip(ctx, finger: str):
    """exp(-k·||tip_f - tip_ref_f||) for one finger."""
    return error(ctx, "tip_pos")[:, :, FINGER_INDEX[finger]]


LEVEL_INDEX = {"level1": torch.tensor([HAND_BODIES.index(n) for n in LEVEL1]),
               "level2": torch.tensor([HAND_BODIES.index(n) for n in LEVEL2])}


def level_error(ctx, level: str) -> torch.Tensor:
    """Mean position error of the level-1 or level-2 tracked bodies, [N, H]."""
    err = error(ctx, "body_pos")
    return err.index_select(-1, _level_index(level, err.device)).mean(-1)


@functools.cache
def _level_index(level: str, device: torch.device) -> torch.Tensor:
    return LEVEL_INDEX[level].to(device)


@exp_kernel("joints_level1")
def joints_level1(ctx):
    """exp(-k·mean error of the level-1 bodies: index/middle proximal, thumb proximal)."""
    return level_error(ctx, "level1")


@exp_kernel("joints_level2")
def joints_level2(ctx):
    """exp(-k·mean error of the remaining (level-2) bodies, tips excluded)."""
    return level_error(ctx, "level2")


@exp_kernel("joints_vel")
def joints_vel(ctx):
    """exp(-k·MAE of the 17 hand bodies' linear velocities, m/s, over bodies and axes)."""
    return (ctx["body_vel"] - ctx["ref_body_vel"]).abs().mean((-2, -1))


@exp_kernel("wrist_linvel")
def wrist_linvel(ctx):
    """exp(-k·MAE of the wrist linear velocity, m/s)."""
    return error(ctx, "wrist_linvel", "mae")


@exp_kernel("wrist_angvel")
def wrist_angvel(ctx):
    """exp(-k·MAE of the wrist angular velocity, rad/s)."""
    return error(ctx, "wrist_angvel", "mae")


@exp_kernel("finger_power")
def finger_power(ctx):
    """exp(-k·Σ_j |τ_j q̇_j|), the finger servos' mechanical power (W)."""
    return (ctx["joint_torque"] * ctx["joint_vel"]).abs().sum(-1)


@exp_kernel("wrist_power")
def wrist_power(ctx):
    """exp(-k·(|F·v| + |T·ω|)) of the wrist servo wrench (W)."""
    w = ctx["wrist_wrench"]
    return (w[..., :3] * ctx["wrist_linvel"]).sum(-1).abs() + (w[..., 3:] * ctx["wrist_angvel"]).sum(-1).abs()


@exp_kernel("object_pos")
def object_pos(ctx):
    """exp(-k·||p_obj - p_obj_ref||)."""
    return error(ctx, "obj_pos")


@exp_kernel("object_rot")
def object_rot(ctx):
    """exp(-k·θ_obj) of the object rotation error angle (rad)."""
    return error(ctx, "obj_quat", "angle")


@exp_kernel("object_linvel")
def object_linvel(ctx):
    """exp(-k·MAE of the object linear velocity)."""
    return error(ctx, "obj_linvel", "mae")


@exp_kernel("object_angvel")
def object_angvel(ctx):
    """exp(-k·MAE of the object angular velocity)."""
    return error(ctx, "obj_angvel", "mae")


@register("contact")
def contact(ctx, near: float = 0.02, far: float = 0.03):
    """The kinematic baseline's contact term: exp(-1 / (Σ_i ||w_i F_i|| + 1e-5)),
    w_i = clamp((far - d_i) / (far - near), 0, 1) with d_i the human fingertip-object distance."""
    w = torch.clamp((far - ctx["ref_tip_distance"]) / (far - near), 0.0, 1.0)
    mag = torch.linalg.norm(ctx["tip_force"] * w[..., None], dim=-1).sum(-1)
    return _hsum(torch.exp(-1.0 / (mag + 1e-5)))


@register("guidance")
def guidance(ctx, tau: float):
    """Tactile guidance: mean_i 1[F_sim_i > tau]·1[F_human_i > tau] (per hand, in [0, 1])."""
    return _hsum(tactile.guidance(ctx["f_sim"], ctx["f_human"], tau))


@register("alignment")
def alignment(ctx, sigma: float):
    """Human-like alignment: mean_i (1 - tanh(|F_sim_i - F_human_i| / sigma))."""
    return _hsum(tactile.alignment(ctx["f_sim"], ctx["f_human"], sigma))


@register("safety")
def safety(ctx, delta: float, lam: float, f_max: float):
    """Contact safety (the paper's form): exp(-lam·Σ_i max(0, F_sim_i - min(F_human_i + delta, f_max))²)."""
    return _hsum(tactile.safety(ctx["f_sim"], ctx["f_human"], delta, lam, f_max))


@register("safety_penalty")
def safety_penalty(ctx, delta: float, f_max: float):
    """Contact safety as a penalty: -Σ_i max(0, F_sim_i - min(F_human_i + delta, f_max))², in N² (≤ 0,
    unbounded below: 3 N over the limit costs 9 weight units, where the paper's form can lose at most 1)."""
    return -_hsum(tactile.excess(ctx["f_sim"], ctx["f_human"], delta, f_max))

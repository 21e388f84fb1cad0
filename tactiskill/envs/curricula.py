"""The kinematic baseline's training curricula: termination thresholds that tighten exponentially, and
gravity (0 -> 1) and object friction (x start -> x1) that relax linearly, all in env steps; evaluation
runs at full gravity and friction with the loosest thresholds."""

from __future__ import annotations

import numpy as np
import torch


def physics_scales(env) -> tuple[float, float]:
    """(gravity scale, object friction scale) of the kinematic baseline's curricula: gravity 0 -> 1
    and friction x``friction_scale_start`` -> x1, linearly in env steps; (1, 1) in evaluation."""
    c = env.cfg
    if env.eval_mode:
        return 1.0, 1.0
    g = min(1.0, env.env_steps / c.gravity_curriculum_steps) if c.gravity_curriculum_steps > 0 else 1.0
    f = 1.0
    if c.friction_curriculum_steps > 0:
        f = 1.0 + (c.friction_scale_start - 1.0) * max(0.0, 1.0 - env.env_steps / c.friction_curriculum_steps)
    return g, f


def apply_curricula(env) -> None:
    scales = physics_scales(env)
    if scales == env._physics_scales:
        return
    m, (g, f) = env.mj_model, scales
    m.opt.gravity[:] = env._g0 * g
    m.geom_friction[env._obj_geoms, 0] = env._friction0 * f
    env.backend.sync_model()  # a device copy of the model (backend=warp) takes the edits
    xfrc = env.backend.t.xfrc  # parked objects keep floating: compensation follows gravity (on the device)
    lift = torch.where(env._parked_t, env._body_mass[None, :] * -float(m.opt.gravity[2]), 0.0)
    xfrc.zero_()
    xfrc[..., 2] = lift.to(xfrc.dtype)
    env._physics_scales = scales


def curriculum_scale(env) -> float:
    c = env.cfg
    if env.eval_mode:
        return c.curriculum_start
    return float((2 * np.e) ** (-env.env_steps / c.curriculum_steps) * (c.curriculum_start - c.curriculum_end)
                 + c.curriculum_end)

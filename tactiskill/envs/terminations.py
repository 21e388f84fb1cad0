"""Episode terminations of the kinematic baseline: fingertip, joint-level, object position and rotation
errors over curriculum-scaled thresholds, the missed-contact rule, and implausible speeds (a physics
blow-up). Returns a failure code per world (0: none; 1.. in ``FAILURE_CAUSES`` order)."""

from __future__ import annotations

import numpy as np
import torch

from .. import keys as K
from ..rewards.kernels import error, level_error
from .curricula import curriculum_scale


def failures(env, td, ctx, bad) -> torch.Tensor:
    c, n = env.cfg, env.num_envs
    s = curriculum_scale(env) / 0.7
    tip_err = error(ctx, "tip_pos")  # [n, h, 5], shared with the reward kernels
    hand_fail = (tip_err > env._tip_threshold * s).flatten(1).any(-1)
    joint_fail = ((level_error(ctx, "level1") > c.level1_threshold * s) |
                  (level_error(ctx, "level2") > c.level2_threshold * s)).any(-1)
    s3 = (curriculum_scale(env) ** 3) / 0.343
    obj_err = error(ctx, "obj_pos").amax(-1)
    rot_err = error(ctx, "obj_quat", "angle").amax(-1) * (180.0 / np.pi)
    # missed contact: the human finger touches (< 5 mm) but the robot finger felt nothing for k steps
    want = ctx["ref_tip_distance"] < c.missed_contact_distance
    felt = ctx["f_sim"] > 1e-3
    env.missed = torch.where(want & ~felt, env.missed + 1, torch.zeros_like(env.missed))
    missed = (env.missed >= c.missed_contact_steps).any(-1).any(-1)
    armed = env.steps >= c.grace_steps
    rules = [(hand_fail, c.terminate_on_hand), (joint_fail, c.terminate_on_hand),
             (obj_err > c.obj_pos_threshold * s3, c.terminate_on_object),
             (rot_err > c.obj_rot_threshold_deg * s3, c.terminate_on_object), (missed, c.missed_contact)]
    # the first failing rule (codes 1..5 in FAILURE_CAUSES order) names the cause
    fired = torch.stack([cond if on else torch.zeros_like(cond) for cond, on in rules], -1) & armed[:, None]
    cause = torch.where(fired.any(-1), fired.to(torch.uint8).argmax(-1) + 1, 0)
    # the kinematic baseline's sanity check: implausible speeds mean the physics blew up
    lin = torch.stack([td[K.WRIST_LINVEL], td[K.OBJ_LINVEL]], 1).reshape(n, -1, 3)
    ang = torch.stack([td[K.WRIST_ANGVEL], td[K.OBJ_ANGVEL]], 1).reshape(n, -1, 3)
    wild = (torch.linalg.norm(lin, dim=-1).amax(-1) > c.max_linvel) | \
           (torch.linalg.norm(ang, dim=-1).amax(-1) > c.max_angvel)
    return torch.where(bad | wild, 6, cause)

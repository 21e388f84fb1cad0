"""Commanded depth: the human's finger force encoded in the reference command.

The refined reference posture stops at the object's surface, so a position servo replaying it squeezes
with almost nothing (0-1 N where the human presses with 10-40 N). The command reference flexes each
finger past the posture in proportion to the force the human presses with:

    q_cmd[t, j] = q[t, j] + clip(depth_gain * F_human[t, f(j)], 0, depth_max)   if F_human[t, f(j)] > threshold

for every flexion joint j of finger f(j) (all but the thumb's yaw); elsewhere q_cmd = q. The posture
``q`` stays the reference that rewards and metrics track; the replay bases command ``q_cmd``. It is part
of the annotation, derived from the glove at retargeting time like the refined contact posture itself,
so every policy row tracks the same reference and no tactile signal reaches a policy at run time.
``depth_gain = 0`` is the paper's reference, q_cmd = q; 0.04 rad/N (the default) lifts 8 of the 11
single-hand lift sequences of the default data under plain PD replay, where the posture lifts 1
(``benchmarks/lifts.py``, docs/experiments/lifts.md).
"""

from __future__ import annotations

import numpy as np

from ..sim.inspire import FINGERS


def joint_layout(joint_names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Which finger (index into FINGERS) each joint belongs to, and which joints flex (all but the thumb's
    yaw): ([J] int, [J] float 0/1)."""
    finger = np.array([FINGERS.index(n.split("_")[0]) for n in joint_names])
    flex = np.array([0.0 if "yaw" in n else 1.0 for n in joint_names])
    return finger, flex


def command_reference(q: np.ndarray, joint_names: list[str], f_human: np.ndarray, gain: float, depth_max: float,
                      threshold: float) -> np.ndarray:
    """``q`` [T, 12] (joints in ``joint_names`` order) plus the commanded depth of ``f_human`` [T, 5] (N)."""
    if gain < 0 or depth_max < 0:
        raise ValueError(f"dataset.retarget.depth_gain and depth_max must be >= 0, got {gain}, {depth_max}")
    finger, flex = joint_layout(joint_names)
    f = np.asarray(f_human, dtype=np.float64)
    depth = np.where(f > threshold, np.clip(gain * f, 0.0, depth_max), 0.0)  # [T, 5]
    return (np.asarray(q) + depth[:, finger] * flex).astype(np.asarray(q).dtype)

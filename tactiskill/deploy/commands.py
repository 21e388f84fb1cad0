"""Joint angles of the 6 actuators -> Inspire commands in [0, 1000] (0 closed, 1000 open).

    cmd_k = clip(1000 · (q_max_k - q_k) / (q_max_k - q_min_k) + offset_k, 0, 1000)

in actuator order (pinky, ring, middle, index, thumb bend, thumb rotation), with the joint ranges of
the simulated hand. The thumb-rotation direction is a flag: sources disagree; the default reads
1000 = not rotated (yaw 0, thumb beside the palm), 0 = opposed (``thumb_rotation_inverted`` flips it).
``offsets`` are per-hand calibration offsets in command units.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..sim.inspire.tables import actuated_limits

CMD_MIN, CMD_MAX = 0, 1000


@dataclass
class CommandMap:
    side: str = "right"
    thumb_rotation_inverted: bool = False
    offsets: tuple = field(default_factory=lambda: (0, 0, 0, 0, 0, 0))

    def __post_init__(self):
        lo, hi = actuated_limits(self.side)
        self.q_min, self.q_max = np.array(lo), np.array(hi)
        if len(self.offsets) != 6:
            raise ValueError(f"offsets: 6 values (actuator order), got {len(self.offsets)}")

    def to_commands(self, q6: np.ndarray) -> np.ndarray:
        q6 = np.asarray(q6, dtype=np.float64)
        if q6.shape[-1] != 6 or not np.all(np.isfinite(q6)):
            raise ValueError(f"to_commands: finite [..., 6] joint angles expected, got shape {q6.shape}")
        frac = (self.q_max - q6) / (self.q_max - self.q_min)
        if self.thumb_rotation_inverted:
            frac[..., 5] = 1.0 - frac[..., 5]
        cmd = 1000.0 * frac + np.asarray(self.offsets, dtype=np.float64)
        return np.clip(np.rint(cmd), CMD_MIN, CMD_MAX).astype(np.int16)

    def to_angles(self, cmd: np.ndarray) -> np.ndarray:
        frac = (np.asarray(cmd, dtype=np.float64) - np.asarray(self.offsets)) / 1000.0
        if self.thumb_rotation_inverted:
            frac[..., 5] = 1.0 - frac[..., 5]
        return self.q_max - frac * (self.q_max - self.q_min)

"""Clock alignment: 120 Hz kinematics and 17 Hz tactile resampled onto the 60 Hz control clock.

The control clock starts at the latest first sample and ends at the earliest last sample of all
streams: ``t_k = t0 + k / rate``.

* Positions (keypoints, wrist, objects): linear interpolation.
* Rotations (wrist, objects): slerp between the bracketing kinematic frames.
* Tactile: each tactile frame is first calibrated to finger-wise newtons at its own timestamp, then
  resampled per finger by linear interpolation *within* contact and non-contact stretches, and by
  zero-order hold across a contact transition (bracketing samples on both sides of the contact
  threshold ``tau``). Contact onsets and releases therefore land on the first control tick at or after
  the tactile sample that shows them (never earlier, at most one control step later), instead of being
  smeared over the ~59 ms between tactile frames as plain linear interpolation would.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..sim import geometry as G
from .calibration import Calibration
from .format import Annotations, ObjectTrack, Sequence

CONTROL_RATE_HZ = 60.0


@dataclass
class AlignedHand:
    keypoints: np.ndarray  # [T, 21, 3]
    wrist_pos: np.ndarray  # [T, 3]
    wrist_quat: np.ndarray  # [T, 4]
    f_human: np.ndarray  # [T, 5] N, fingers thumb..pinky
    taxel_force: np.ndarray  # [T, 162] N (zero-order hold, for heat maps)


@dataclass
class AlignedSequence:
    sequence_id: str
    time: np.ndarray  # [T] control clock, s (same time base as the sequence and its phases)
    rate_hz: float
    hands: dict[str, AlignedHand]
    objects: dict[str, ObjectTrack]
    annotations: Annotations
    hand_scale: float

    @property
    def num_frames(self) -> int:
        return len(self.time)


def _bracket(t_src: np.ndarray, t: np.ndarray):
    i = np.clip(np.searchsorted(t_src, t, side="right") - 1, 0, len(t_src) - 2)
    w = np.clip((t - t_src[i]) / (t_src[i + 1] - t_src[i]), 0.0, 1.0)
    return i, w


def interp_linear(t_src: np.ndarray, x: np.ndarray, t: np.ndarray) -> np.ndarray:
    i, w = _bracket(t_src, t)
    w = w.reshape((-1,) + (1,) * (x.ndim - 1))
    return x[i] * (1.0 - w) + x[i + 1] * w


def interp_quat(t_src: np.ndarray, q: np.ndarray, t: np.ndarray) -> np.ndarray:
    i, w = _bracket(t_src, t)
    return G.slerp(q[i], q[i + 1], w)


def resample_tactile(t_src: np.ndarray, f: np.ndarray, t: np.ndarray, tau: float) -> np.ndarray:
    """Onset-preserving resampling of forces ``f`` [K, F] (see module docstring)."""
    i, w = _bracket(t_src, t)
    a, b = f[i], f[i + 1]
    lin = a * (1.0 - w[:, None]) + b * w[:, None]
    out = np.where((a > tau) != (b > tau), a, lin)
    # at or past a sample time the sample itself holds
    exact = np.isclose(w, 1.0)
    out[exact] = b[exact]
    return out


def control_clock(seq: Sequence, rate: float = CONTROL_RATE_HZ) -> np.ndarray:
    starts = [seq.time[0]] + [h.tactile_time[0] for h in seq.hands.values()]
    ends = [seq.time[-1]] + [h.tactile_time[-1] for h in seq.hands.values()]
    t0, t1 = max(starts), min(ends)
    n = int(np.floor((t1 - t0) * rate + 1e-9)) + 1
    return t0 + np.arange(n) / rate


def align(seq: Sequence, calibrations: dict[str, Calibration], rate: float = CONTROL_RATE_HZ,
          tau: float = 0.3) -> AlignedSequence:
    """Resample a sequence onto the control clock with calibrated finger forces."""
    t = control_clock(seq, rate)
    hands = {}
    for side, h in seq.hands.items():
        if h.calibration_id not in calibrations:
            raise KeyError(f"sequence {seq.sequence_id}: no calibration {h.calibration_id!r} for the {side} glove")
        cal = calibrations[h.calibration_id]
        f_native = cal.finger_force(h.tactile_adc)
        taxel = cal.taxel_force(h.tactile_adc)
        zoh = np.clip(np.searchsorted(h.tactile_time, t + 1e-9, side="right") - 1, 0, len(h.tactile_time) - 1)
        hands[side] = AlignedHand(
            keypoints=interp_linear(seq.time, h.keypoints.astype(np.float64), t),
            wrist_pos=interp_linear(seq.time, h.wrist_pos, t),
            wrist_quat=interp_quat(seq.time, h.wrist_quat, t),
            f_human=resample_tactile(h.tactile_time, f_native, t, tau),
            taxel_force=taxel[zoh],
        )
    objects = {n: ObjectTrack(interp_linear(seq.time, o.pos, t), interp_quat(seq.time, o.quat, t))
               for n, o in seq.objects.items()}
    return AlignedSequence(seq.sequence_id, t, rate, hands, objects, seq.annotations, seq.hand_scale)

"""Sensor-to-sim alignment, step (1) of the paper's method: raw glove ADC -> finger-wise newtons.

Two models, chosen with ``method``:

``piezo`` (default): per taxel, the exact inverse of a power-law piezoresistor on a voltage divider,
    ``F = exp(alpha + beta · log(a / (4095 - a)))`` for ``a > a_on`` and 0 below, i.e.
    ``F = [c · a / (4095 - a)]^(1/n)`` with ``beta = 1/n``, ``alpha = log(c)/n``. It is monotone, steep
    near full scale (the ADC saturates) and flat at zero; fitted by least squares in log space on the
    force-gauge presses of that taxel.
``linear``: the paper appendix's ``F = k · (ADC - offset)`` per taxel (clipped at 0), least squares.

The finger-wise map ``M_i`` sums the calibrated taxel forces over finger ``i``'s regions (default all
three segments: tip, middle, proximal): ``F_i = Σ_{t ∈ finger i} g_t(a_t)`` in N.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import layout as L
from .glove import ADC_MAX

METHODS = ("piezo", "linear")
ON_MARGIN_LSB = 50.0


@dataclass
class CalibrationRecords:
    """Force-gauge presses of one glove: one row per press (taxel index 0-161, force N, raw ADC)."""

    glove_id: str
    taxel: np.ndarray
    force: np.ndarray
    adc: np.ndarray

    def validate(self, where: str = "calibration") -> None:
        n = len(self.taxel)
        for name in ("force", "adc"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"{where}: field '{name}' has {len(getattr(self, name))} rows, 'taxel' has {n}")
        if n == 0:
            raise ValueError(f"{where}: no calibration presses")
        if not np.all(np.isfinite(self.force)) or np.any(self.force < 0):
            raise ValueError(f"{where}: field 'force' must be finite and >= 0")
        if np.any((self.taxel < 0) | (self.taxel >= L.NUM_CELLS)):
            raise ValueError(f"{where}: field 'taxel' out of range 0..{L.NUM_CELLS - 1}")
        if np.any(self.adc > ADC_MAX):
            raise ValueError(f"{where}: field 'adc' exceeds {ADC_MAX}")


@dataclass
class Calibration:
    method: str
    glove_id: str
    p0: np.ndarray  # [162] alpha (piezo) or k (linear)
    p1: np.ndarray  # [162] beta (piezo) or offset (linear)
    a_on: np.ndarray  # [162] activation ADC
    quality: dict = field(default_factory=dict)
    segments: tuple[str, ...] = ("tip", "middle", "proximal")

    def taxel_force(self, adc: np.ndarray) -> np.ndarray:
        """Calibrated force (N) per cell [..., 162]; bend cells and unfitted taxels read 0."""
        a = np.asarray(adc, dtype=float)
        if a.shape[-1] != L.NUM_CELLS:
            raise ValueError(f"taxel_force: last dim must be {L.NUM_CELLS}, got {a.shape}")
        on = a > self.a_on
        if self.method == "piezo":
            x = np.log(np.clip(a, 1.0, ADC_MAX - 1.0) / (ADC_MAX - np.clip(a, 1.0, ADC_MAX - 1.0)))
            f = np.exp(self.p0 + self.p1 * x)
        else:
            f = np.maximum(self.p0 * (a - self.p1), 0.0)
        return np.where(on & np.isfinite(self.p0), f, 0.0)

    def finger_force(self, adc: np.ndarray) -> np.ndarray:
        """Finger-wise force F_human [..., 5] (N), fingers in :data:`layout.FINGERS` order."""
        tf = self.taxel_force(adc)
        return np.stack([tf[..., L.finger_taxels(f, self.segments)].sum(-1) for f in L.FINGERS], -1)

    def to_json(self) -> str:
        d = {"method": self.method, "glove_id": self.glove_id, "segments": list(self.segments),
             "p0": _nan_list(self.p0), "p1": _nan_list(self.p1), "a_on": _nan_list(self.a_on),
             "quality": self.quality}
        return json.dumps(d)

    @classmethod
    def from_json(cls, text: str) -> Calibration:
        d = json.loads(text)
        arr = lambda k: np.array([np.nan if v is None else v for v in d[k]], dtype=float)
        return cls(d["method"], d["glove_id"], arr("p0"), arr("p1"), arr("a_on"), d["quality"], tuple(d["segments"]))

    def save(self, path: Path) -> None:
        from ..io import atomic_write_text

        atomic_write_text(Path(path), self.to_json())


def _nan_list(a):
    return [None if not np.isfinite(v) else float(v) for v in a]


def fit_calibration(rec: CalibrationRecords, method: str = "piezo",
                    segments=("tip", "middle", "proximal")) -> Calibration:
    """Fit the per-taxel maps from force-gauge presses and report fit quality per finger."""
    if method not in METHODS:
        raise ValueError(f"calibration.method must be one of {METHODS}, got {method!r}")
    rec.validate(f"calibration {rec.glove_id!r}")
    p0 = np.full(L.NUM_CELLS, np.nan)
    p1 = np.full(L.NUM_CELLS, np.nan)
    a_on = np.full(L.NUM_CELLS, np.inf)
    for t in np.unique(rec.taxel):
        m = rec.taxel == t
        f, a = rec.force[m], rec.adc[m].astype(float)
        base = a[f <= 0].max() if np.any(f <= 0) else 0.0
        thr = base + ON_MARGIN_LSB
        use = (f > 0) & (a > thr) & (a < ADC_MAX)
        if use.sum() < 3:
            continue
        a_on[t] = thr
        if method == "piezo":
            x = np.log(a[use] / (ADC_MAX - a[use]))
            beta, alpha = np.polyfit(x, np.log(f[use]), 1)
            p0[t], p1[t] = alpha, beta
        else:
            k, c = np.polyfit(a[use], f[use], 1)
            p0[t], p1[t] = k, -c / k
    cal = Calibration(method, rec.glove_id, p0, p1, a_on, segments=tuple(segments))
    cal.quality = calibration_quality(cal, rec)
    return cal


def calibration_quality(cal: Calibration, rec: CalibrationRecords, min_force: float = 0.5) -> dict:
    """Per-finger (and palm) fit quality on the presses: RMSE (N), mean relative error, R²."""
    adc = np.zeros((len(rec.taxel), L.NUM_CELLS))
    adc[np.arange(len(rec.taxel)), rec.taxel] = rec.adc
    pred = cal.taxel_force(adc)[np.arange(len(rec.taxel)), rec.taxel]
    out = {}
    for name in list(L.FINGERS) + ["palm"]:
        idx = L.region_taxels("palm") if name == "palm" else L.finger_taxels(name)
        m = np.isin(rec.taxel, idx)
        if not m.any():
            continue
        err = pred[m] - rec.force[m]
        big = m & (rec.force > min_force)
        ss = np.sum((rec.force[m] - rec.force[m].mean()) ** 2)
        out[name] = {
            "rmse_N": float(np.sqrt(np.mean(err**2))),
            "mean_rel_err": float(np.mean(np.abs(pred[big] - rec.force[big]) / rec.force[big])) if big.any() else None,
            "r2": float(1.0 - np.sum(err**2) / ss) if ss > 0 else None,
            "presses": int(m.sum()),
        }
    return out


def format_quality(cal: Calibration) -> str:
    lines = [f"calibration {cal.glove_id} ({cal.method}): per-finger fit on the gauge presses"]
    for name, q in cal.quality.items():
        rel = "n/a" if q["mean_rel_err"] is None else f"{100 * q['mean_rel_err']:.1f}%"
        lines.append(f"  {name:<7} rmse {q['rmse_N']:.3f} N  mean rel err (>0.5 N) {rel:>6}  "
                     f"R2 {q['r2']:.4f}  presses {q['presses']}")
    return "\n".join(lines)

"""Piezoresistive taxel physics: newtons -> raw 12-bit ADC (``shared/reference/tactile_glove_and_mano.md`` §4.3).

Per taxel the resistance follows a power law ``R(F) = R1 · F^-n`` (F in N), read through a voltage
divider with load ``R_M`` on a 12-bit ADC: ``ADC = 4095 · R_M / (R_M + R)``. Steep at low force,
saturating near full scale. On top of that the model adds what real gloves do:

* part-to-part variation: ``n ~ N(0.85, 0.05)`` clipped to [0.7, 1.0], ``R1`` log-normal around 6 kΩ
  (σ = 20 %);
* an activation threshold per taxel (0.1-0.2 N) below which the film reads unloaded (~1 MΩ);
* saturation of the per-taxel force at 20 N;
* hysteresis: the effective force is ``F·(1 + h/2·s)`` with a state ``s`` in [-1, 1] that moves toward
  -1 while loading and +1 while unloading (rate-independent play, total gap ``h`` = 6 %);
* creep: under load the output drifts up by ``c`` (2 %) with time constant 3 s, relaxing when unloaded;
* ADC noise (3 LSB, Gaussian) and rounding to integers in [0, 4095].

This is the "known non-linear sensor" the calibration is judged against, and the glove of the
synthetic dataset.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ADC_MAX = 4095


@dataclass
class GloveModel:
    n: np.ndarray  # [K] power-law exponent
    r1: np.ndarray  # [K] ohm at 1 N
    activation: np.ndarray  # [K] N
    r_load: float = 10_000.0
    r_unloaded: float = 1.0e6
    saturation: float = 20.0
    hysteresis: float = 0.06
    hysteresis_force: float = 2.0  # N of travel that swings the hysteresis state fully
    creep: float = 0.02
    creep_tau: float = 3.0
    noise_lsb: float = 3.0

    @classmethod
    def sample(cls, num_taxels: int, rng: np.random.Generator, **overrides) -> GloveModel:
        n = np.clip(rng.normal(0.85, 0.05, num_taxels), 0.7, 1.0)
        r1 = 6000.0 * np.exp(rng.normal(0.0, 0.2, num_taxels))
        act = rng.uniform(0.1, 0.2, num_taxels)
        return cls(n=n, r1=r1, activation=act, **overrides)

    def adc_static(self, force: np.ndarray) -> np.ndarray:
        """Noise-free ADC (float) of a static force [..., K] (no hysteresis or creep)."""
        f = np.minimum(np.asarray(force, dtype=float), self.saturation)
        with np.errstate(divide="ignore"):
            r = np.where(f > self.activation, self.r1 * np.power(np.maximum(f, 1e-9), -self.n), self.r_unloaded)
        r = np.minimum(r, self.r_unloaded)
        return ADC_MAX * self.r_load / (self.r_load + r)

    def simulate(self, force: np.ndarray, dt: float | np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Raw integer ADC [T, K] for a force time series [T, K] sampled every ``dt`` seconds."""
        force = np.asarray(force, dtype=float)
        t_len, k = force.shape
        dts = np.broadcast_to(np.asarray(dt, dtype=float), (t_len,))
        s = np.zeros(k)
        c = np.zeros(k)
        prev = np.zeros(k)
        out = np.empty((t_len, k))
        for i in range(t_len):
            f = force[i]
            df = f - prev
            s = np.clip(s + np.sign(df) * -1.0 * np.minimum(np.abs(df) / self.hysteresis_force, 2.0), -1.0, 1.0)
            loaded = f > self.activation
            c = c + (self.creep * loaded - c) * (1.0 - np.exp(-dts[i] / self.creep_tau))
            eff = f * (1.0 + 0.5 * self.hysteresis * s) * (1.0 + c)
            out[i] = self.adc_static(eff)
            prev = f
        out += rng.normal(0.0, self.noise_lsb, out.shape)
        return np.clip(np.rint(out), 0, ADC_MAX).astype(np.uint16)


def press_protocol(model: GloveModel, taxels: np.ndarray, rng: np.random.Generator,
                   forces=None, hold_s: float = 0.5, rate_hz: float = 17.0):
    """Force-gauge calibration presses, one taxel at a time: a loading then unloading staircase.

    Returns (taxel [P], force [P] N, adc [P]) with one record per step, read at the end of its hold.
    """
    forces = np.geomspace(0.25, 18.0, 12) if forces is None else np.asarray(forces, dtype=float)
    stair = np.concatenate([[0.0], forces, forces[::-1][1:], [0.0]])  # unloaded reads give the baseline
    per_step = max(1, int(round(hold_s * rate_hz)))
    series = np.repeat(stair, per_step)
    rec_t, rec_f, rec_a = [], [], []
    for t in taxels:
        sub = GloveModel(n=model.n[[t]], r1=model.r1[[t]], activation=model.activation[[t]],
                         r_load=model.r_load, r_unloaded=model.r_unloaded, saturation=model.saturation,
                         hysteresis=model.hysteresis, hysteresis_force=model.hysteresis_force,
                         creep=model.creep, creep_tau=model.creep_tau, noise_lsb=model.noise_lsb)
        adc = sub.simulate(series[:, None], 1.0 / rate_hz, rng)[:, 0]
        idx = np.arange(per_step - 1, len(series), per_step)
        rec_t.append(np.full(len(idx), t))
        rec_f.append(series[idx])
        rec_a.append(adc[idx])
    return np.concatenate(rec_t), np.concatenate(rec_f), np.concatenate(rec_a)

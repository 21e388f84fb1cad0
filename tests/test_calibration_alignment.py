"""Finger-wise calibration against a known piezoresistive glove, and clock alignment."""

import numpy as np
import pytest

from tactiskill import geometry as G
from tactiskill.data import layout as L
from tactiskill.data.align import align, interp_quat, resample_tactile
from tactiskill.data.calibration import Calibration, CalibrationRecords, fit_calibration, format_quality
from tactiskill.data.glove import GloveModel, press_protocol

from .conftest import finger_forces_to_taxels, make_sequence


def _glove_and_records(seed=0):
    rng = np.random.default_rng(seed)
    glove = GloveModel.sample(L.NUM_CELLS, rng)
    t, f, a = press_protocol(glove, L.PRESSURE, rng)
    return glove, CalibrationRecords("g", t, f, a), rng


def _grasp_forces(rng, seconds=20.0, rate=17.0):
    """Finger forces [K, 5]: repeated grasps with smooth rise, hold with tremor, and release."""
    t = np.arange(int(seconds * rate)) / rate
    f = np.zeros((len(t), 5))
    for i in range(5):
        for start in np.arange(0.5, seconds - 2.0, 2.5):
            peak = rng.uniform(0.6, 12.0)
            env = np.clip((t - start) / 0.3, 0, 1) * np.clip((start + 1.6 - t) / 0.3, 0, 1)
            f[:, i] += peak * env * (1 + 0.05 * np.sin(7 * t + i))
    return f


def test_piezo_calibration_recovers_finger_forces_and_beats_linear():
    glove, rec, rng = _glove_and_records()
    truth = _grasp_forces(rng)
    adc = glove.simulate(finger_forces_to_taxels(truth, rng), 1 / 17.0, rng)
    errs = {}
    for method in ("piezo", "linear"):
        cal = fit_calibration(rec, method)
        est = cal.finger_force(adc)
        big = truth > 0.5
        errs[method] = float(np.mean(np.abs(est[big] - truth[big]) / truth[big]))
        print(format_quality(cal))
    print(f"finger force mean relative error above 0.5 N: piezo {100 * errs['piezo']:.2f}%, "
          f"linear {100 * errs['linear']:.2f}%")
    assert errs["piezo"] <= 0.05
    assert errs["linear"] > 2 * errs["piezo"]


def test_calibration_is_monotone_and_zero_when_unloaded():
    _, rec, _ = _glove_and_records(1)
    cal = fit_calibration(rec)
    adc = np.zeros((200, L.NUM_CELLS))
    adc[:, L.PRESSURE] = np.linspace(30, 4000, 200)[:, None]
    f = cal.taxel_force(adc)[:, L.PRESSURE]
    assert np.all(f[:3] == 0)  # baseline reads no force
    assert np.all(np.diff(f[10:], axis=0) >= 0)
    assert np.all(f[:, :] >= 0) and np.all(cal.taxel_force(adc)[:, L.BEND] == 0)
    back = Calibration.from_json(cal.to_json())
    np.testing.assert_allclose(back.finger_force(adc), cal.finger_force(adc))
    q = cal.quality["index"]
    assert q["r2"] > 0.98 and q["presses"] == 12 * 25


def test_unknown_calibration_method_is_named():
    _, rec, _ = _glove_and_records()
    with pytest.raises(ValueError, match="calibration.method.*'cubic'"):
        fit_calibration(rec, "cubic")


def test_resampling_preserves_contact_onsets_within_one_control_step():
    rng = np.random.default_rng(3)
    tt = np.cumsum(1 / 17.0 + rng.uniform(-0.004, 0.004, 200))
    f = np.zeros((200, 5))
    onsets = {}
    for i in range(5):
        k = 20 + 15 * i + int(rng.integers(0, 5))
        f[k:k + 40, i] = rng.uniform(1.0, 5.0)
        onsets[i] = (tt[k], tt[k + 40])  # onset, and release = first sample back at zero
    t = tt[0] + np.arange(int((tt[-1] - tt[0]) * 60)) / 60.0
    out = resample_tactile(tt, f, t, tau=0.3)
    for i, (on, off) in onsets.items():
        t_on = t[np.argmax(out[:, i] > 0.3)]
        t_off = t[np.flatnonzero(out[:, i] > 0.3)[-1] + 1]
        assert on <= t_on < on + 1 / 60.0 + 1e-9
        assert off <= t_off < off + 1 / 60.0 + 1e-9
    # plain linear interpolation would start the onset a full tactile interval early
    lin = np.interp(t, tt, f[:, 0])
    assert t[np.argmax(lin > 0.3)] < onsets[0][0] - 1 / 60.0


def test_alignment_resamples_all_streams_onto_60hz():
    seq = make_sequence(sides=("right", "left"), seconds=3.0)
    gloves_rng = np.random.default_rng(0)
    cals = {}
    for side in ("right", "left"):
        g = GloveModel.sample(L.NUM_CELLS, gloves_rng)
        cals[f"glove_{side}"] = fit_calibration(CalibrationRecords(f"glove_{side}", *press_protocol(g, L.PRESSURE, gloves_rng)))
    al = align(seq, cals)
    dt = np.diff(al.time)
    np.testing.assert_allclose(dt, 1 / 60.0, atol=1e-9)
    assert al.time[0] >= seq.time[0] and al.time[-1] <= seq.time[-1]
    n = al.num_frames
    assert al.hands["left"].keypoints.shape == (n, 21, 3) and al.hands["right"].f_human.shape == (n, 5)
    # linear object motion is reproduced exactly; quaternions stay unit
    np.testing.assert_allclose(al.objects["box"].pos[:, 0], 0.001 * (al.time - seq.time[0]) * 120, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(al.hands["right"].wrist_quat, axis=1), 1.0, atol=1e-9)


def test_slerp_is_exact_for_constant_rate_rotation():
    t_src = np.arange(10) / 10.0
    axis = np.array([0.3, -0.5, 0.8])
    q = G.from_axis_angle(np.broadcast_to(axis, (10, 3)), 2.0 * t_src)
    t = np.linspace(0, 0.9, 37)
    np.testing.assert_allclose(G.angle(interp_quat(t_src, q, t), G.from_axis_angle(np.broadcast_to(axis, (37, 3)), 2.0 * t)),
                               0.0, atol=1e-6)


def test_show_cli_renders_png(dataset_root, tmp_path):
    from tactiskill.data.__main__ import main

    out = tmp_path / "seq2.png"
    assert main(["show", str(dataset_root), "seq2", "--out", str(out)]) == 0
    assert out.stat().st_size > 20_000
    assert main(["show", str(dataset_root), "nope", "--out", str(out)]) == 2

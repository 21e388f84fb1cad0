"""tactiskill.data: the TactiDex format (round trip, one test per class of bad input), finger-wise calibration
against a known piezoresistive glove, and clock alignment."""

import json
import shutil

import h5py
import numpy as np
import pytest

from tactiskill.data import layout as L
from tactiskill.data.align import align, interp_quat, resample_tactile
from tactiskill.data.calibration import Calibration, CalibrationRecords, fit_calibration, format_quality
from tactiskill.data.dataset import TactiDexDataset
from tactiskill.data.format import DataError, read_sequence, write_sequence
from tactiskill.data.glove import GloveModel, press_protocol
from tactiskill.sim import geometry as G
from .conftest import finger_forces_to_taxels, make_sequence


def test_round_trip_is_bit_identical(tmp_path):
    seq = make_sequence(sides=("right", "left"))
    path = tmp_path / "s.h5"
    write_sequence(path, seq)
    back = read_sequence(path)
    assert back.sequence_id == seq.sequence_id and back.annotations == seq.annotations
    np.testing.assert_array_equal(back.time, seq.time)
    for side in ("right", "left"):
        a, b = seq.hands[side], back.hands[side]
        for name in ("keypoints", "wrist_pos", "wrist_quat", "tactile_time", "tactile_adc"):
            x, y = getattr(a, name), getattr(b, name)
            assert x.dtype == y.dtype, name
            assert x.tobytes() == y.tobytes(), name
    assert back.objects["box"].pos.tobytes() == seq.objects["box"].pos.tobytes()
    assert back.debug["right/finger_force"].tobytes() == seq.debug["right/finger_force"].tobytes()


def test_dataset_opens_lazily_and_validates(dataset_root):
    ds = TactiDexDataset(dataset_root)
    assert len(ds) == 3 and ds.ids == ["seq0", "seq1", "seq2"]
    assert ds.validate() == 3
    assert len(TactiDexDataset(dataset_root, split="eval")) == 1
    assert ds["seq2"].sides == ("right", "left")
    assert [s.sequence_id for s in ds] == ds.ids


def _corrupt(root, edit):
    path = root / "sequences" / "seq0.h5"
    with h5py.File(path, "r+") as f:
        edit(f)
    return path


def _replace(f, key, data):
    del f[key]
    f.create_dataset(key, data=data)


BAD_INPUTS = {
    "missing field": (lambda f: f.__delitem__("hands/right/wrist_pos"), "hands/right/wrist_pos.*missing"),
    "wrong shape": (lambda f: _replace(f, "hands/right/keypoints", np.zeros((360, 20, 3), np.float32)),
                    "hands/right/keypoints.*wrong shape"),
    "wrong dtype": (lambda f: _replace(f, "hands/right/tactile_adc", f["hands/right/tactile_adc"][()].astype(np.float32)),
                    "hands/right/tactile_adc.*wrong dtype"),
    "nan": (lambda f: f["hands/right/wrist_pos"].__setitem__((5, 1), np.nan), "hands/right/wrist_pos.*NaN"),
    "non-monotonic timestamps": (lambda f: f["hands/right/tactile_time"].__setitem__(4, 0.0),
                                 "hands/right/tactile_time.*not strictly increasing"),
    "rate out of tolerance": (lambda f: _replace(f, "time", f["time"][()] * 2.0), "'time'.*rate 60.00 Hz outside 120"),
    "non-unit quaternion": (lambda f: f["objects/box/quat"].__setitem__(7, [1.0, 0.2, 0.0, 0.0]),
                            "objects/box/quat.*non-unit quaternion at frame 7"),
    "unknown format version": (lambda f: f.attrs.__setitem__("format_version", "9.9"), "unknown format version '9.9'"),
    "rate not a number": (lambda f: f.attrs.__setitem__("kin_rate_hz", "fast"), "'@kin_rate_hz': 'fast' is not a number"),
    "keypoints in the wrong units": (lambda f: f["hands/right/keypoints"].__setitem__((3, 4, 0), 1e6),
                                     "hands/right/keypoints.*1e\\+06 m .*outside the ±5 m workspace"),
    "object far away": (lambda f: f["objects/box/pos"].__setitem__((0, 2), -40.0), "objects/box/pos.*outside"),
}


@pytest.mark.parametrize("case", sorted(BAD_INPUTS))
def test_bad_input_names_file_and_field(dataset_root, case):
    edit, pattern = BAD_INPUTS[case]
    path = _corrupt(dataset_root, edit)
    ds = TactiDexDataset(dataset_root)
    with pytest.raises(DataError, match=pattern) as err:
        ds["seq0"]
    assert str(path) in str(err.value)
    with pytest.raises(DataError, match=pattern):
        ds.validate()


def test_unknown_object_is_rejected(dataset_root):
    def rename(f):
        f.move("objects/box", "objects/teapot")
    path = _corrupt(dataset_root, rename)
    with pytest.raises(DataError, match=r"objects/teapot.*unknown object") as err:
        TactiDexDataset(dataset_root)["seq0"]
    assert str(path) in str(err.value)


def test_truncated_file_is_rejected(dataset_root):
    path = dataset_root / "sequences" / "seq1.h5"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(DataError, match=r"seq1.h5.*(corrupt or truncated|unreadable)"):
        TactiDexDataset(dataset_root)["seq1"]


def test_corrupt_manifest_and_missing_files(dataset_root, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(dataset_root, bad)
    (bad / "manifest.json").write_text("{not json")
    with pytest.raises(DataError, match="manifest.json.*not valid JSON"):
        TactiDexDataset(bad)
    m = json.loads((dataset_root / "manifest.json").read_text())
    m["format_version"] = "0.1"
    (bad / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(DataError, match="format_version.*'0.1'"):
        TactiDexDataset(bad)
    (bad / "manifest.json").write_text((dataset_root / "manifest.json").read_text())
    (bad / "sequences" / "seq2.h5").unlink()
    (bad / "objects" / "box.obj").write_text("garbage")
    with pytest.raises(DataError) as err:
        TactiDexDataset(bad).validate()
    assert "seq2.h5: file does not exist" in str(err.value)
    assert "object 'box'" in str(err.value)


def test_failed_write_keeps_the_previous_file(tmp_path):
    path = tmp_path / "s.h5"
    seq = make_sequence()
    write_sequence(path, seq)
    before = path.read_bytes()
    broken = make_sequence()
    broken.hands["right"].keypoints = object()  # h5py cannot store this
    with pytest.raises(Exception):
        write_sequence(path, broken)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["s.h5"]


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
    assert main(["show", f"root={dataset_root}", "sequence=seq2", f"out={out}"]) == 0
    assert out.stat().st_size > 20_000
    assert main(["show", f"root={dataset_root}", "sequence=nope", f"out={out}"]) == 2


def _manifest(root):
    return json.loads((root / "manifest.json").read_text())


def _write(root, m):
    (root / "manifest.json").write_text(json.dumps(m))


@pytest.mark.parametrize("case,pattern", [
    ("nan mass", r"object 'box': field 'mass' must be finite and > 0, got nan"),
    ("negative friction", r"object 'box': field 'friction' must be finite and >= 0, got -0.5"),
    ("zero scale", r"object 'box': field 'scale' must be finite and > 0"),
    ("num_frames", r"sequence seq0: field 'num_frames' is 10 but .*seq0.h5 has 360"),
    ("side", r"sequence seq0: field 'side' is 'LH' but .*seq0.h5 has 'RH'"),
    ("id", r"sequence seq0: field 'id' is 'seq0' but .*seq0.h5 has 'seqX'"),
    ("subject", r"sequence seq0: field 'subject' is 's99' but .*seq0.h5 has"),
    ("task", r"sequence seq0: field 'task' is 'juggle' but .*seq0.h5 has"),
    ("objects", r"sequence seq0: field 'objects' is \['ghost'\] but .*seq0.h5 has"),
    ("duration_s", r"sequence seq0: field 'duration_s' is 99.0 but .*seq0.h5 has"),
    ("mass and density", r"object 'box': give field 'mass' or field 'density', not both"),
    ("density", r"object 'box': field 'density' must be finite and > 0, got -3"),
])
def test_validate_checks_the_manifest_against_itself_and_the_files(dataset_root, case, pattern):
    m = _manifest(dataset_root)
    box, e0 = m["objects"]["box"], m["sequences"][0]
    if case == "nan mass":
        box["mass"] = float("nan")
    elif case == "negative friction":
        box["friction"] = -0.5
    elif case == "zero scale":
        box["scale"] = [1.0, 0.0, 1.0]
    elif case == "num_frames":
        e0["num_frames"] = 10
    elif case == "side":
        e0["side"] = "LH"
    elif case in ("subject", "task", "objects", "duration_s"):
        e0[case] = {"subject": "s99", "task": "juggle", "objects": ["ghost"], "duration_s": 99.0}[case]
    elif case == "mass and density":
        box["density"] = 500.0
    elif case == "density":
        box.pop("mass")
        box["density"] = -3
    elif case == "id":
        _corrupt(dataset_root, lambda f: f.attrs.__setitem__("sequence_id", "seqX"))
    _write(dataset_root, m)
    with pytest.raises(DataError, match=pattern):
        TactiDexDataset(dataset_root).validate()


@pytest.mark.parametrize("edit,pattern", [
    (lambda m: m.__setitem__("sequences", {"seq0": {}}), "field 'sequences' must be a list of entries, got dict"),
    (lambda m: m["sequences"][1].pop("file"), r"field 'sequences\[1\].file': missing or not a string"),
    (lambda m: m["sequences"][2].__setitem__("id", "seq0"), r"field 'sequences\[2\].id': duplicate id 'seq0'"),
    (lambda m: m.__setitem__("objects", ["box"]), "field 'objects' must be a mapping, got list"),
])
def test_a_malformed_manifest_is_named_when_the_dataset_opens(dataset_root, edit, pattern):
    m = _manifest(dataset_root)
    edit(m)
    _write(dataset_root, m)
    with pytest.raises(DataError, match=pattern) as err:
        TactiDexDataset(dataset_root)
    assert "manifest.json" in str(err.value)


def test_a_damaged_object_header_names_the_file(dataset_root):
    path = dataset_root / "sequences" / "seq0.h5"
    with h5py.File(path, "r") as f:
        header = h5py.h5o.get_info(f["hands/right/keypoints"].id).addr  # the dataset's object header
    data = bytearray(path.read_bytes())
    for k in range(header, header + 64):
        data[k] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(DataError, match="seq0.h5") as err:
        TactiDexDataset(dataset_root)["seq0"]
    assert "Traceback" not in str(err.value)


def _set_box(root, scale, mm=False):
    """The template's 5 cm box, its file in millimetres if ``mm``, and its manifest ``scale``."""
    import trimesh

    box = trimesh.creation.box([0.05, 0.05, 0.05])
    if mm:
        box.apply_scale(1000.0)
    box.export(root / "objects" / "box.obj")
    m = json.loads((root / "manifest.json").read_text())
    m["objects"]["box"]["scale"] = scale
    (root / "manifest.json").write_text(json.dumps(m))
    return TactiDexDataset(root)


def test_the_manifest_scale_is_what_retargeting_and_the_simulator_see(dataset_root):
    """A mesh in millimetres with scale 0.001 is the same 5 cm box for the retargeting (same fingertip
    distances, no 244 TiB SDF grid), the simulator's mass properties and the cache key's geometry;
    per-axis scale stretches it; scale 1 is the file itself, so existing cache keys stay valid."""
    import trimesh

    from tactiskill.retarget.process import cache_key, process_sequence
    from tactiskill.retarget.retarget import RetargetConfig
    from tactiskill.sim.objects import ObjectSpec, prepare

    cheap = RetargetConfig(iters=40, refine_iters=15, penetration_iters=10)
    ds = _set_box(dataset_root, 1.0)
    assert ds.object_mesh("box") == dataset_root / "objects" / "box.obj"
    key_m, demo_m = cache_key(ds, "seq0", cheap), process_sequence(ds, "seq0", cheap)
    ds = _set_box(dataset_root, [2.0, 1.0, 1.0])
    np.testing.assert_allclose(trimesh.load(ds.object_mesh("box"), force="mesh").extents, [0.1, 0.05, 0.05], atol=1e-7)
    assert cache_key(ds, "seq0", cheap) != key_m
    ds = _set_box(dataset_root, 0.001, mm=True)
    mesh = trimesh.load(ds.object_mesh("box"), force="mesh")
    np.testing.assert_allclose(mesh.extents, [0.05] * 3, atol=1e-7)
    prep = prepare(ObjectSpec("box", ds.object_mesh("box"), mass=0.1))
    np.testing.assert_allclose(np.diag(prep.inertia), [0.1 * 0.05 ** 2 / 6] * 3, rtol=1e-4)
    demo_mm = process_sequence(ds, "seq0", cheap)
    d_m, d_mm = demo_m.hands["right"].tip_distance, demo_mm.hands["right"].tip_distance
    assert np.abs(d_m).max() < 0.5 and np.abs(d_mm - d_m).max() < 1e-3  # metres: the same box


def _textured_scan(path):
    """A textured OBJ as scanners write it: every face its own vertices (UV seams), a material and image."""
    import trimesh
    from PIL import Image

    box = trimesh.creation.box(extents=(0.06, 0.04, 0.03))
    verts = box.vertices[box.faces].reshape(-1, 3)
    mesh = trimesh.Trimesh(verts, np.arange(len(verts)).reshape(-1, 3), process=False)
    uv = np.tile([[0.05, 0.05], [0.95, 0.05], [0.05, 0.95]], (len(box.faces), 1))
    image = Image.fromarray((np.random.default_rng(0).random((16, 16, 3)) * 255).astype(np.uint8))
    mesh.visual = trimesh.visual.TextureVisuals(uv=uv, image=image)
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh.export(path)
    assert not trimesh.load(path, force="mesh").is_watertight  # split at its seams as loaded
    return path


def test_add_object_checks_decomposes_drops_and_writes_the_manifest_entry(dataset_root, tmp_path):
    import trimesh

    from tactiskill.data.__main__ import main
    from tactiskill.data.add_object import add_object

    scan = _textured_scan(tmp_path / "scan" / "scan.obj")
    rep = add_object(dataset_root, scan, "scan_box", mass=0.2)
    assert rep["drop"]["settled"] and rep["entry"] == {"mesh": "objects/scan_box.obj", "mass": 0.2, "friction": 1.0,
                                                       "scale": 1.0}
    assert (dataset_root / "objects" / "scan_box_preview.png").stat().st_size > 10_000
    # a ring in millimetres, scaled per axis: concave, so several convex parts; through the command line
    trimesh.creation.annulus(r_min=20.0, r_max=30.0, height=10.0, sections=32).export(tmp_path / "ring_mm.stl")
    assert main(["add-object", f"root={dataset_root}", f"mesh={tmp_path / 'ring_mm.stl'}", "name=ring",
                 "scale=[0.001,0.0012,0.002]", "density=800", "friction=0.8"]) == 0
    ds = TactiDexDataset(dataset_root)
    ring = ds.objects["ring"]
    assert ring["scale"] == [0.001, 0.0012, 0.002] and ring["friction"] == 0.8
    sim = trimesh.load(ds.object_mesh("ring"), force="mesh")  # what retargeting and the simulator load
    np.testing.assert_allclose(sim.extents, [0.06, 0.072, 0.02], atol=1e-4)
    assert ring["mass"] == pytest.approx(800 * sim.volume, rel=1e-3)
    assert trimesh.load(ds.object_mesh("scan_box"), force="mesh").is_watertight  # written welded
    assert ds.validate() > 0
    # bad meshes and names: a clear error, the dataset untouched
    before = (dataset_root / "manifest.json").read_bytes()
    box = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    box.update_faces(np.arange(len(box.faces))[2:])
    box.export(tmp_path / "open.stl")
    with pytest.raises(ValueError, match=r"open.stl: mesh is not watertight \(4 open edges"):
        add_object(dataset_root, tmp_path / "open.stl", "open_box", mass=0.05)
    with pytest.raises(DataError, match="object 'ring' exists already"):
        add_object(dataset_root, tmp_path / "ring_mm.stl", "ring", scale=0.001, mass=0.05)
    with pytest.raises(DataError, match="exactly one of mass"):
        add_object(dataset_root, scan, "other", mass=0.1, density=500)
    assert (dataset_root / "manifest.json").read_bytes() == before
    assert not (dataset_root / "objects" / "open_box.obj").exists()


def test_the_drop_test_says_when_an_object_has_not_come_to_rest():
    import trimesh

    from tactiskill.data.add_object import drop_test
    from tactiskill.sim.objects import ObjectSpec

    box = ObjectSpec("box", trimesh.creation.box(extents=(0.04, 0.04, 0.04)), mass=0.1)
    assert drop_test(box).settled
    falling = drop_test(box, seconds=0.1, height=0.3)  # still in the air after 0.1 s
    assert not falling.settled and "above the table" in falling.why and "still moves" in falling.why

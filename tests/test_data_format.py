"""The TactiDex format: round trip, and one test per class of bad input."""

import json
import shutil

import h5py
import numpy as np
import pytest

from tactiskill.data.dataset import TactiDexDataset
from tactiskill.data.format import DataError, read_sequence, write_sequence

from .conftest import make_sequence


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

"""Synthetic TactiDex: generated data validates and is physically consistent."""

import json

import numpy as np
import pytest
import trimesh

from tactiskill.sim import geometry as G
from tactiskill.data import layout as L
from tactiskill.data.dataset import TactiDexDataset
from tactiskill.data.synthetic.generate import generate_synthetic
from tactiskill.data.synthetic.hand import human_hand_spec


def test_human_hand_has_20_dof_21_keypoints_and_132_taxels():
    for side in ("right", "left"):
        m = human_hand_spec(side, scale=1.05).compile()
        assert m.njnt == 20 and m.nu == 20
        assert sum(1 for i in range(m.nsite) if m.site(i).name.startswith("kp_")) == 21
        assert m.nsensor == L.NUM_PRESSURE


def test_generated_dataset_validates_with_stated_rates(synth_root):
    ds = TactiDexDataset(synth_root)
    assert ds.validate() == 8
    sides = {e["side"] for e in ds.entries}
    assert sides >= {"RH", "BiH"} or sides >= {"LH", "BiH"}
    for seq in ds:
        dt = np.diff(seq.time)
        assert 1 / np.median(dt) == pytest.approx(120.0, rel=0.01)
        for h in seq.hands.values():
            tdt = np.diff(h.tactile_time)
            assert 1 / np.median(tdt) == pytest.approx(17.0, rel=0.05)
            assert tdt.std() > 1e-4  # jitter is present
            assert h.tactile_adc.dtype == np.uint16 and h.tactile_adc.max() <= 4095
        assert [p[0] for p in seq.annotations.phases][:3] == ["approach", "grasp", "manipulate"]


def test_forces_rise_at_grasp_and_fall_at_release(synth_root):
    ds = TactiDexDataset(synth_root)
    for seq in ds:
        for side, h in seq.hands.items():
            f = seq.debug[f"{side}/finger_force"].sum(1)
            app = seq.phase("approach")
            man = seq.phase("manipulate")
            rel = seq.phase("release")
            tt = h.tactile_time
            during = f[(tt > man[0]) & (tt < man[1])]
            before = f[tt < app[1] - 0.3]
            after = f[tt >= min(rel[1] - 0.25, tt[-3])]  # end of the release (the tactile stream may stop early)
            if during.max() < 0.5:  # the idle hand of a bimanual handover phase
                continue
            assert during.mean() > 5 * max(before.mean(), 0.05), seq.sequence_id
            assert after.mean() < 0.3 * during.mean(), seq.sequence_id


def test_pressing_fingertips_touch_the_object_surface(synth_root):
    ds = TactiDexDataset(synth_root)
    dists = []
    for seq in ds:
        meshes = {n: trimesh.load(ds.object_mesh(n), force="mesh") for n in seq.objects}
        for side, h in seq.hands.items():
            tips = h.keypoints[:, [4, 8, 12, 16, 20]]
            tip_force = seq.debug[f"{side}/taxel_force"][:, [L.finger_taxels(i, ("tip",)) for i in range(5)]].sum(-1)
            for k in np.linspace(0, len(h.tactile_time) - 1, 25).astype(int):
                pressing = np.flatnonzero(tip_force[k] > 1.0)
                if not len(pressing):
                    continue
                frame = int(np.argmin(np.abs(seq.time - h.tactile_time[k])))
                per_obj = []
                for name, track in seq.objects.items():  # the object a fingertip presses is the nearest
                    local = G.rotate(G.conj(track.quat[frame]), tips[frame, pressing] - track.pos[frame])
                    per_obj.append(np.abs(trimesh.proximity.signed_distance(meshes[name], local)))
                dists.extend(np.min(per_obj, axis=0).tolist())
    dists = np.array(dists)
    print(f"fingertip-to-surface distance while the tip presses: median {1e3 * np.median(dists):.1f} mm, "
          f"90th pct {1e3 * np.percentile(dists, 90):.1f} mm over {len(dists)} samples")
    assert len(dists) > 20
    assert np.median(dists) < 0.004
    assert np.percentile(dists, 90) < 0.01


def test_calibration_recovers_ground_truth_finger_forces(synth_root):
    ds = TactiDexDataset(synth_root)
    err, n = [], 0
    for seq in ds:
        for side, h in seq.hands.items():
            cal = ds.calibration(h.calibration_id)
            est = cal.finger_force(h.tactile_adc)
            gt = seq.debug[f"{side}/finger_force"]
            m = gt > 0.5
            err.extend((np.abs(est[m] - gt[m]) / gt[m]).tolist())
            n += m.sum()
    print(f"calibrated vs ground-truth finger force, mean relative error above 0.5 N: {100 * np.mean(err):.2f}% (n={n})")
    assert n > 50 and np.mean(err) <= 0.05


@pytest.mark.slow
def test_generation_is_deterministic_and_resumes(tmp_path, synth_root):
    root = tmp_path / "again"
    generate_synthetic(root, 3, seed=3, workers=1, quiet=True)
    first = json.loads((root / "manifest.json").read_text())["sequences"]
    stamps = {e["id"]: (root / e["file"]).stat().st_mtime_ns for e in first}
    ref = json.loads((synth_root / "manifest.json").read_text())["sequences"]
    for e in first:  # same seed -> the same sequences, byte for byte, as the 8-sequence run
        match = [r for r in ref if r["id"] == e["id"]]
        if match:
            assert (root / e["file"]).read_bytes() == (synth_root / match[0]["file"]).read_bytes()
    generate_synthetic(root, 5, seed=3, workers=1, quiet=True)  # "resume" to more sequences
    after = json.loads((root / "manifest.json").read_text())["sequences"]
    assert len(after) == 5
    for sid, st in stamps.items():
        assert (root / f"sequences/{sid}.h5").stat().st_mtime_ns == st  # not redone
    with pytest.raises(ValueError, match="seed 3"):
        generate_synthetic(root, 5, seed=4, workers=1, quiet=True)
    # indices=[i]: exactly sequence i of the seed, the same bytes as in the full run
    one = tmp_path / "one"
    sid = ref[1]["id"]
    stats = generate_synthetic(one, 0, seed=3, workers=1, quiet=True, indices=[int(sid.rsplit("_", 1)[1])])
    assert stats["accepted"] == 1 and [e["id"] for e in json.loads((one / "manifest.json").read_text())["sequences"]] == [sid]
    assert (one / f"sequences/{sid}.h5").read_bytes() == (synth_root / f"sequences/{sid}.h5").read_bytes()


@pytest.mark.slow
def test_a_killed_generation_resumes_without_redoing_finished_sequences(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    root = tmp_path / "killed"
    cmd = [sys.executable, "-m", "tactiskill.data", "generate", f"root={root}", "num_sequences=4", "seed=5", "workers=1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=os.environ.copy())
    deadline = time.time() + 120
    while time.time() < deadline and not list((root / "sequences").glob("*.h5")):
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = {p.name: p.stat().st_mtime_ns for p in (root / "sequences").glob("*.h5")}
    assert done, "nothing was written before the kill"
    stats = generate_synthetic(root, 4, seed=5, workers=1, quiet=True)
    assert not list(root.rglob(".*.tmp"))  # a temporary left by the kill is cleaned up
    assert stats["accepted"] == 4
    for name, st in done.items():
        assert (root / "sequences" / name).stat().st_mtime_ns == st
    assert TactiDexDataset(root).validate() == 4


@pytest.mark.slow
def test_a_sequence_written_before_the_state_update_is_adopted_not_redone(tmp_path):
    """The kill can fall between a sequence's atomic write and the run state's update: the resumed run
    reads that file back instead of regenerating it, and the manifest comes out the same."""
    root = tmp_path / "between"
    generate_synthetic(root, 1, seed=5, workers=1, quiet=True)
    state_path = root / "generate_state.json"
    state = json.loads(state_path.read_text())
    before = json.loads((root / "manifest.json").read_text())["sequences"]
    (seq,) = (root / "sequences").glob("*.h5")
    mtime = seq.stat().st_mtime_ns
    index = next(k for k, v in state["outcomes"].items() if v["entry"])
    del state["outcomes"][index]
    state_path.write_text(json.dumps(state))
    stats = generate_synthetic(root, 1, seed=5, workers=1, quiet=True)
    assert stats["accepted"] == 1 and seq.stat().st_mtime_ns == mtime
    assert json.loads((root / "manifest.json").read_text())["sequences"] == before
    assert index in json.loads(state_path.read_text())["outcomes"]


@pytest.mark.slow
def test_forked_workers_run_after_the_parent_ran_parallel_torch(tmp_path, synth_root):
    """A process that has run a parallel torch operation, then generates with two forked workers (a
    fresh cache, so the workers run CoACD's OpenMP decomposition): this hung forever while the
    workers inherited the parent's OpenMP thread count; they must finish with the same bytes."""
    import os
    import subprocess
    import sys

    code = ("import sys, torch\n"
            "torch.set_num_threads(2)\n"
            "assert float(torch.randn(4_000_000).exp().sum()) > 0\n"
            "from tactiskill.data.synthetic.generate import generate_synthetic\n"
            "print(generate_synthetic(sys.argv[1], 2, seed=3, workers=2, quiet=True)['accepted'])\n")
    root = tmp_path / "forked"
    env = {**os.environ, "TACTISKILL_CACHE": str(tmp_path / "cache")}
    out = subprocess.run([sys.executable, "-c", code, str(root)], env=env, timeout=240, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split()[-1] == "2"
    ref = {e["id"]: e["file"] for e in json.loads((synth_root / "manifest.json").read_text())["sequences"]}
    made = json.loads((root / "manifest.json").read_text())["sequences"]
    assert any(e["id"] in ref for e in made)
    for e in made:
        if e["id"] in ref:
            assert (root / e["file"]).read_bytes() == (synth_root / ref[e["id"]]).read_bytes()


def test_a_holdout_is_shared_out_over_the_configurations_in_proportion():
    """dataset=bench holds out 8 of 81 sequences: per configuration its share (largest remainders), seeded;
    without a holdout each configuration keeps ~10 %."""
    from collections import Counter

    from tactiskill.data.synthetic.generate import assign_splits

    def split(sizes, holdout, seed=1):
        entries = [{"side": side} for side, n in sizes.items() for _ in range(n)]
        assign_splits(entries, seed, holdout)
        return entries, Counter(e["side"] for e in entries if e["split"] == "eval")

    entries, held = split({"RH": 28, "LH": 27, "BiH": 26}, 8)  # shares 2.77, 2.67, 2.57
    assert held == {"RH": 3, "LH": 3, "BiH": 2}
    assert [e["split"] for e in split({"RH": 28, "LH": 27, "BiH": 26}, 8)[0]] == [e["split"] for e in entries]
    assert split({"RH": 28, "LH": 27, "BiH": 26}, 8, seed=2)[0] != entries  # another seed, other sequences
    assert split({"RH": 12, "LH": 12, "BiH": 12}, None)[1] == {"RH": 1, "LH": 1, "BiH": 1}
    assert split({"RH": 12, "LH": 12, "BiH": 12}, 0)[1] == {}
    with pytest.raises(ValueError, match="holdout"):
        split({"RH": 2}, 2)


def test_a_balanced_generation_takes_a_third_from_each_configuration(tmp_path):
    """balance=true (dataset=bench): the manifest holds n/3 sequences of each of RH, LH and BiH, the
    first accepted of each, and the indices of a full configuration are never attempted."""
    from tactiskill.data.synthetic.generate import _quota, configuration

    assert _quota(81) == {"RH": 27, "LH": 27, "BiH": 27} and _quota(5) == {"RH": 2, "LH": 2, "BiH": 1}
    assert [configuration(i) for i in (0, 5, 6, 8, 9, 14, 15, 18)] == ["RH", "RH", "BiH", "BiH", "LH", "LH", "BiH", "RH"]
    stats = generate_synthetic(tmp_path, 3, seed=3, workers=1, quiet=True, balance=True)
    m = json.loads((tmp_path / "manifest.json").read_text())
    assert stats["accepted"] == 3 and sorted(e["side"] for e in m["sequences"]) == ["BiH", "LH", "RH"]
    tried = sorted(int(i) for i in json.loads((tmp_path / "generate_state.json").read_text())["outcomes"])
    kept = {e["side"]: int(e["id"].rsplit("_", 1)[1]) for e in m["sequences"]}
    for i in tried:  # nothing was attempted for a configuration after its one sequence was accepted
        assert i <= kept[configuration(i)], (i, kept)


def test_the_shipped_grasp_table_matches_the_code():
    """Every grasp the generator looks up is in the shipped table under the key the code computes now: an
    edit of ``hand.py`` or ``sim.py`` that changes the keys would make a fresh machine search the grasps
    again (minutes) and possibly find others, so that its default data would differ from a warm cache's."""
    from tactiskill.data.synthetic.grasps import SUBJECT_SCALES, _packaged_table, grasp_key, table_jobs

    table = _packaged_table()
    want = [grasp_key(*job) for job in table_jobs(SUBJECT_SCALES)]
    missing = [k for k in want if k not in table]
    assert len(want) == 340 and not missing, (
        f"{len(missing)} of {len(want)} grasps are not in the shipped table (first: {missing[:3]}): if the search "
        "behaves as before, run `python -m tactiskill.data.synthetic.grasps --rekey`; else rebuild the table "
        "and bump the data version (objects.DATA_VERSION)")


def test_each_data_version_makes_its_own_egg_and_an_unknown_version_is_refused(tmp_path):
    """Version 3's egg stands on its pole, which a 0.1 degree tilt (a recorded pose's mocap noise) tips
    over and rolls away; version 4's lies on its side and stays put (within 1 mm and 3 degrees); every
    other object is the same in both; a version the generator cannot make is refused before anything is
    written."""
    from tactiskill.data.add_object import drop_test
    from tactiskill.data.synthetic.generate import generate_synthetic
    from tactiskill.data.synthetic.objects import VERSIONS, catalog
    from tactiskill.sim.geometry import from_axis_angle
    from tactiskill.sim.objects import ObjectSpec

    assert VERSIONS == (3, 4)
    tilt = tuple(from_axis_angle(np.array([1.0, 0.0, 0.0]), np.radians(0.1)))
    result = {}
    for v in VERSIONS:
        egg = catalog(v)["egg"]
        ext = egg.mesh().extents
        assert (ext[2] > ext[0]) == (v == 3), (v, ext)  # standing: tallest along z
        spec = ObjectSpec("egg", egg.mesh(), mass=egg.mass, quat=tilt)
        result[v] = drop_test(spec, seconds=1.5, timestep=1 / 480, height=0.0005)
    assert result[3].tilt_deg > 30.0 and result[3].drift > 0.005, result[3]
    assert result[4].settled and result[4].tilt_deg < 3.0 and result[4].drift < 0.001, result[4]
    same = [n for n in catalog(4) if n != "egg"]
    assert all(np.array_equal(catalog(3)[n].mesh().vertices, catalog(4)[n].mesh().vertices) for n in same)
    with pytest.raises(ValueError, match="version 2 is not one this generator makes"):
        generate_synthetic(tmp_path / "v2", 1, version=2)
    assert not (tmp_path / "v2").exists()

"""Retargeting: FK consistency with the simulator, stage-1 accuracy, tactile refinement, the cache."""

import mujoco
import numpy as np
import pytest
import torch
import trimesh

from tactiskill.sim import geometry as G
from tactiskill.sim.inspire import hand_spec
from tactiskill.retarget.geometry import ObjectSDF, bps_code
from tactiskill.retarget.kinematics import hand_kinematics
from tactiskill.retarget.retarget import RetargetConfig, contact_intervals, kinematic_retarget


@pytest.mark.parametrize("side", ["right", "left"])
def test_pytorch_kinematics_matches_mujoco(side):
    kin = hand_kinematics(side)
    model = hand_spec(side).compile()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    q = rng.uniform(kin.lower.numpy(), kin.upper.numpy(), size=(8, 12))
    p = rng.normal(0, 0.1, (8, 3))
    quat = G.normalize(rng.normal(size=(8, 4)))
    _, tips, _ = kin.world_points(torch.tensor(q, dtype=torch.float32), torch.tensor(p, dtype=torch.float32),
                                  torch.tensor(G.to_matrix(quat), dtype=torch.float32))
    for i in range(8):
        for j, name in enumerate(kin.joint_names):
            data.joint(name).qpos = q[i, j]
        mujoco.mj_kinematics(model, data)
        for f, finger in enumerate(["thumb", "index", "middle", "ring", "pinky"]):
            ref = p[i] + G.rotate(quat[i], data.site(f"{finger}_tip").xpos)
            assert np.linalg.norm(tips[i, f].numpy() - ref) < 1e-5


def test_stage1_recovers_a_robot_trajectory_from_its_own_keypoints():
    """Keypoints produced by the robot itself must be matched almost exactly."""
    kin = hand_kinematics("right")
    t = 40
    rng = np.random.default_rng(1)
    lo, hi = kin.lower.numpy(), kin.upper.numpy()
    q = lo + (hi - lo) * (0.3 + 0.3 * np.sin(np.linspace(0, 2, t))[:, None] * rng.uniform(0.5, 1, 12))
    wp = np.c_[np.linspace(0, 0.05, t), np.zeros(t), np.full(t, 0.2)]
    wq = G.from_axis_angle(np.tile([0.0, 0.0, 1.0], (t, 1)), np.linspace(0, 0.3, t))
    with torch.no_grad():
        kp, tips, _ = kin.world_points(torch.tensor(q, dtype=torch.float32), torch.tensor(wp, dtype=torch.float32),
                                       torch.tensor(G.to_matrix(wq), dtype=torch.float32))
    human = np.zeros((t, 21, 3))
    human[:, kin.keypoints] = kp.numpy()
    human[:, 0] = wp
    cfg = RetargetConfig(wrist_offset=(0.0, 0.0, 0.0), iters=400)
    sol = kinematic_retarget(kin, human, wp, wq, cfg)
    err = np.linalg.norm(sol.tips - tips.numpy(), axis=-1)
    assert err.mean() < 0.004, err.mean()
    # smoothness: no frame-to-frame jumps larger than the motion itself
    assert np.abs(np.diff(sol.q, axis=0)).max() < 0.2


def test_sdf_sign_and_gradient():
    box = trimesh.creation.box([0.04, 0.04, 0.04])
    sdf = ObjectSDF(box, resolution=0.002)
    pts = torch.tensor([[0.0, 0.0, 0.0], [0.03, 0.0, 0.0], [0.0, 0.0, 0.021], [0.2, 0.0, 0.0]], requires_grad=True)
    phi = sdf(pts)
    np.testing.assert_allclose(phi.detach().numpy(), [-0.02, 0.01, 0.001, 0.18], atol=1.5e-3)
    phi[1].backward()
    assert pts.grad[1, 0] > 0.5  # distance grows moving away from the face


def test_bps_code_is_shape_only_and_deterministic():
    a = bps_code(trimesh.creation.box([0.05, 0.05, 0.05]))
    b = bps_code(trimesh.creation.box([0.05, 0.05, 0.05]))
    c = bps_code(trimesh.creation.icosphere(3, radius=0.03))
    assert a.shape == (128,) and np.allclose(a, b) and not np.allclose(a, c)


def test_contact_intervals():
    act = np.zeros((10, 5), bool)
    act[2:5, 1] = True
    act[4:6, 0] = True
    act[8:9, 3] = True
    assert contact_intervals(act) == [(2, 6), (8, 9)]


def test_the_opposing_point_lies_across_the_object_from_the_pressing_fingers():
    """Pads on a box's -x face: the point across is on its +x face, on the line through the pads' contacts
    weighted by force, along their push (a pad on an adjacent face with less force is left out); an idle
    thumb, idle fingers or a thin cut give none."""
    from tactiskill.retarget.opposition import opposing_point

    sdf = ObjectSDF(trimesh.creation.box([0.06, 0.04, 0.05]), resolution=0.002)
    pads = np.array([[0.0, 0.03, 0.0], [-0.031, 0.0, 0.01], [-0.0305, 0.0, -0.01], [-0.03, 0.01, 0.0], [0.0, 0.0, 0.1]])
    force = np.array([9.0, 4.0, 2.0, 2.0, 0.0])
    active = np.array([True, True, True, True, False])
    goal = opposing_point(sdf, pads, force, active)
    np.testing.assert_allclose(goal, [0.03, 0.01 * 2 / 8, 0.01 * 2 / 8], atol=1e-3)
    on_top = pads.copy()
    on_top[1] = [-0.02, 0.0, 0.0255]  # the index on the top face, with less force than the two on the side
    goal = opposing_point(sdf, on_top, [9.0, 3.0, 2.0, 2.0, 0.0], active)
    np.testing.assert_allclose(goal, [0.03, 0.005, -0.005], atol=1e-3)  # across from the middle and ring alone
    assert opposing_point(sdf, pads, force, [False, True, True, True, False]) is None  # the thumb idle
    assert opposing_point(sdf, pads, force, [True, False, False, False, False]) is None  # no finger presses
    thin = ObjectSDF(trimesh.creation.box([0.003, 0.04, 0.05]), resolution=0.0005)
    assert opposing_point(thin, pads * [0.05, 1, 1], force, active) is None


def _rh_sequence(ds):
    return next(e["id"] for e in ds.entries if e["side"] == "RH")


@pytest.mark.slow
def test_the_refinement_keeps_the_hand_above_the_table(synth_root):
    """A table top raised to where the reference hand dips under it: with the table term the refined
    hand's samples end (nearly) above it, without it they stay where the fit put them."""
    from tactiskill.data.dataset import TactiDexDataset
    from tactiskill.retarget.process import process_sequence
    from tactiskill.retarget.retarget import _t
    from tactiskill.retarget.surface import below_table

    ds = TactiDexDataset(synth_root)
    sid = _rh_sequence(ds)
    kin = hand_kinematics("right", "full")

    def lowest(demo):
        h = demo.hands["right"]
        with torch.no_grad():
            _, _, samples = kin.world_points(_t(h.q), _t(h.wrist_pos), _t(G.to_matrix(h.wrist_quat)))
        return (samples[..., 2] - kin.sample_radius).amin(-1).numpy(), samples

    cheap = dict(iters=40, refine_iters=15, penetration_iters=40)
    free, _ = lowest(process_sequence(ds, sid, RetargetConfig(table_weight=0.0, **cheap)))
    table_z = float(np.quantile(free, 0.2))  # a fifth of the frames reach under it
    low_off, s_off = lowest(process_sequence(ds, sid, RetargetConfig(table_weight=0.0, table_z=table_z, **cheap)))
    low_on, s_on = lowest(process_sequence(ds, sid, RetargetConfig(table_weight=1.0, table_z=table_z, **cheap)))
    np.testing.assert_array_equal(low_off, free)  # table_z alone changes nothing
    depth_off, depth_on = table_z - low_off.min(), table_z - low_on.min()
    assert depth_off > 0.003 and (low_off < table_z).mean() > 0.15
    assert depth_on < 0.2 * depth_off and (low_on < table_z - 0.001).mean() < 0.02
    assert float(below_table(kin, s_on, table_z).sum()) < 0.05 * float(below_table(kin, s_off, table_z).sum())


@pytest.mark.slow
def test_refinement_removes_penetration_and_restores_contact(synth_root):
    from tactiskill.data.dataset import TactiDexDataset
    from tactiskill.retarget.process import process_sequence

    ds = TactiDexDataset(synth_root)
    demo = process_sequence(ds, _rh_sequence(ds))
    q = demo.quality["right"]
    print("retarget quality", q)
    assert q["after"]["max_penetration_mm"] <= 2.0 < q["before"]["max_penetration_mm"]
    assert q["after"]["contact_consistency"] >= 0.8  # dataset-level figures: see the process CLI
    assert q["after"]["contact_consistency"] > q["before"]["contact_consistency"] + 0.2
    assert q["after"]["tip_err_mean_cm"] <= 2.5
    h = demo.hands["right"]
    n = demo.num_frames
    assert h.q.shape == (n, 12) and h.f_human.shape == (n, 5) and h.contact.dtype == bool
    assert next(iter(demo.objects.values())).bps.shape == (128,)
    np.testing.assert_allclose(np.diff(demo.time), 1 / 60.0, atol=1e-9)


def test_command_reference_flexes_each_pressing_finger_by_its_force():
    """q_cmd = q + clip(gain * F_human, 0, depth_max) on every flexion joint of a finger the human presses
    with (above the threshold); the thumb's yaw and the fingers that do not press keep the posture."""
    from tactiskill.retarget.depth import command_reference
    from tactiskill.sim.inspire import joint_names

    names = joint_names("right")
    q = np.full((2, 12), 0.1, dtype=np.float32)
    f = np.array([[5.0, 10.0, 0.2, 0.0, 3.0], [0.0, 0.0, 0.0, 0.0, 0.0]])  # thumb 5 N, index 10 N, middle 0.2 N
    cmd = command_reference(q, names, f, gain=0.04, depth_max=0.25, threshold=0.3)
    want = q.copy()
    want[0, names.index("thumb_proximal_pitch_joint")] += 0.2  # 0.04 x 5 N
    want[0, names.index("thumb_intermediate_joint")] += 0.2
    want[0, names.index("thumb_distal_joint")] += 0.2
    want[0, [names.index("index_proximal_joint"), names.index("index_intermediate_joint")]] += 0.25  # 0.4 clipped
    want[0, [names.index("pinky_proximal_joint"), names.index("pinky_intermediate_joint")]] += 0.12  # 0.04 x 3 N
    np.testing.assert_allclose(cmd, want, atol=1e-6)  # middle (0.2 N < 0.3 N) and the thumb yaw unchanged
    assert cmd.dtype == q.dtype
    np.testing.assert_array_equal(command_reference(q, names, f, 0.0, 0.25, 0.3), q)  # gain 0: the posture
    with pytest.raises(ValueError, match="depth_gain"):
        command_reference(q, names, f, -0.1, 0.25, 0.3)


def test_sharp_edges_and_the_distance_to_them_by_hand():
    """A 4 cm cube's 12 edges are its sharp ones (its faces' diagonals are not); a point 1 cm above the
    middle of the top face is 2.24 cm from the nearest edge, one 5 mm out from an edge's middle 5 mm
    from it, one beyond a corner its distance to the corner."""
    from tactiskill.retarget.surface import edge_distance, sharp_edges

    a, b = sharp_edges(ObjectSDF(trimesh.creation.box((0.04, 0.04, 0.04))))
    assert len(a) == 12
    np.testing.assert_allclose(torch.linalg.norm(b - a, dim=-1).numpy(), 0.04, atol=1e-6)
    pts = torch.tensor([[0.0, 0.0, 0.03], [0.025, 0.0, 0.02], [0.03, 0.03, 0.03]])
    want = [np.hypot(0.02, 0.01), 0.005, np.sqrt(3) * 0.01]
    np.testing.assert_allclose(edge_distance(pts, a, b).numpy(), want, atol=1e-6)
    ball = sharp_edges(ObjectSDF(trimesh.creation.icosphere(3, 0.03)))
    assert len(ball[0]) == 0 and torch.isinf(edge_distance(pts, *ball)).all()


def test_cache_hits_and_invalidates(synth_root, tmp_path, monkeypatch):
    import shutil

    from tactiskill.data.dataset import TactiDexDataset
    from tactiskill.retarget import process as P

    monkeypatch.setenv("TACTISKILL_CACHE", str(tmp_path / "cache"))
    root = tmp_path / "ds"
    shutil.copytree(synth_root, root)
    ds = TactiDexDataset(root)
    sid = _rh_sequence(ds)
    cheap = RetargetConfig(iters=20, refine_iters=5, penetration_iters=5)
    _, hit = P.load_or_process(ds, sid, cheap)
    assert not hit
    _, hit = P.load_or_process(ds, sid, cheap)
    assert hit
    _, hit = P.load_or_process(ds, sid, RetargetConfig(iters=21, refine_iters=5, penetration_iters=5))
    assert not hit  # another config is another entry
    keys = {(w, z): P.cache_key(ds, sid, RetargetConfig(table_weight=w, table_z=z)) for w in (0.0, 1.0) for z in (0.0, 0.01)}
    assert keys[0.0, 0.0] == keys[0.0, 0.01]  # the table's height is hashed only where the table term is on
    assert len({keys[0.0, 0.0], keys[1.0, 0.0], keys[1.0, 0.01]}) == 3
    # the commanded depth is applied on load: the same entry, another command reference, the same posture
    plain, _ = P.load_or_process(ds, sid, RetargetConfig(iters=20, refine_iters=5, penetration_iters=5, depth_gain=0.0))
    deep, hit = P.load_or_process(ds, sid, RetargetConfig(iters=20, refine_iters=5, penetration_iters=5, depth_gain=0.04))
    assert hit
    hp, hd = plain.hands["right"], deep.hands["right"]
    np.testing.assert_array_equal(hp.q_cmd, hp.q)
    np.testing.assert_array_equal(hd.q, hp.q)
    assert (hd.q_cmd >= hd.q).all() and (hd.q_cmd > hd.q + 1e-3).any()
    # changing the input sequence invalidates it
    import h5py

    with h5py.File(root / ds.entry(sid)["file"], "r+") as f:
        f["hands/right/wrist_pos"][0, 0] += 1e-4
    _, hit = P.load_or_process(TactiDexDataset(root), sid, cheap)
    assert not hit
    # a crash while writing leaves no entry behind (atomic write), and the old one survives
    key = P.cache_key(TactiDexDataset(root), sid, cheap)
    before = P.cache_path(key).read_bytes()

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(P.np, "savez", boom)
    with pytest.raises(KeyboardInterrupt):
        P.ProcessedDemo.load(P.cache_path(key)).save(P.cache_path(key))
    assert P.cache_path(key).read_bytes() == before
    assert not [p for p in P.cache_path(key).parent.iterdir() if p.name.startswith(".")]
    monkeypatch.undo()
    monkeypatch.setenv("TACTISKILL_CACHE", str(tmp_path / "cache"))
    # an entry written before the human keypoints were stored gets them from the aligned sequence
    ds = TactiDexDataset(root)
    demo = P.ProcessedDemo.load(P.cache_path(key))
    kp = demo.hands["right"].human_keypoints
    assert kp.shape == (demo.num_frames, 21, 3)
    np.testing.assert_allclose(kp[:, [4, 8, 12, 16, 20]], demo.hands["right"].human_tips)
    demo.hands["right"].human_keypoints = None
    demo.save(P.cache_path(key))
    assert P.ProcessedDemo.load(P.cache_path(key)).hands["right"].human_keypoints is None
    again, hit = P.load_or_process(ds, sid, cheap)
    assert hit and np.array_equal(again.hands["right"].human_keypoints, kp)
    assert P.ProcessedDemo.load(P.cache_path(key)).hands["right"].human_keypoints is not None  # written back


@pytest.mark.slow
def test_show_overlays_human_keypoints_on_the_retargeted_robot(synth_root, tmp_path):
    from tactiskill.data.__main__ import main
    from tactiskill.data.dataset import TactiDexDataset

    sid = _rh_sequence(TactiDexDataset(synth_root))
    out = tmp_path / "s.png"
    assert main(["show", f"root={synth_root}", f"sequence={sid}", f"out={out}", "retarget=true"]) == 0
    import imageio.v2 as imageio

    img = imageio.imread(tmp_path / "s_retarget.png")
    assert img.shape[0] == 400 and img.shape[1] == 1600
    red = (img[..., 0] > 150) & (img[..., 1] < 80) & (img[..., 2] < 80)
    assert red.sum() > 20  # the human fingertip markers are drawn
    assert img.std() > 10


@pytest.mark.slow
@pytest.mark.parametrize("side", ["right", "left"])
def test_full_collision_model_matches_mujoco_geom_distances(side):
    """The full model's pad distances are MuJoCo's own distances between each distal link's collision
    geometry and the object (the sparse tip-site estimate can be off by a centimetre)."""
    from tactiskill.sim.inspire import FINGERS
    from tactiskill.retarget.kinematics import DISTAL_LINKS
    from tactiskill.retarget.surface import surface_distances

    kin = hand_kinematics(side, "full")
    size = 0.03  # a ball: smooth, so the link's surface sampling (8 mm) is the only approximation
    sdf = ObjectSDF(trimesh.creation.icosphere(subdivisions=4, radius=size))
    spec = hand_spec(side)
    ball = spec.worldbody.add_body(name="ball", mocap=True)
    ball.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[size, 0, 0])
    model = spec.compile()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(2)
    fromto = np.zeros(6)
    ball_geom = model.body("ball").geomadr[0]
    t = lambda x: torch.tensor(np.asarray(x), dtype=torch.float32)[None]  # noqa: E731
    errors, checked = [], 0
    while checked < 12:
        q = rng.uniform(kin.lower.numpy(), kin.upper.numpy())
        for j, name in enumerate(kin.joint_names):
            data.joint(name).qpos = q[j]
        mujoco.mj_kinematics(model, data)
        f = rng.integers(5)
        link = model.body(DISTAL_LINKS[FINGERS[f]])
        # the ball just beside the distal link, on a random side
        direction = G.normalize(rng.normal(size=3))
        data.mocap_pos[0] = data.xpos[link.id] + direction * (size + rng.uniform(0.004, 0.02))
        mujoco.mj_kinematics(model, data)
        geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == link.id and model.geom_contype[g]]
        truth = min(mujoco.mj_geomDistance(model, data, g, ball_geom, 0.1, fromto) for g in geoms)
        if not 0.0 < truth < 0.01:
            continue
        _, tips, samples = kin.world_points(t(q), t(np.zeros(3)), t(np.eye(3)))
        _, pads = surface_distances(kin, sdf, tips, samples, t(data.mocap_pos[0]), t(np.eye(3)))
        errors.append(abs(pads[0, f].item() - truth))
        checked += 1
    assert np.max(errors) < 0.0015 and np.mean(errors) < 0.0008, errors


@pytest.mark.slow
def test_full_collision_model_refinement_keeps_the_whole_hand_out_and_smooth(synth_root):
    """The full model refines against every collision geom of the hand: measured on that geometry the
    reference stays out of the object where the sparse model lets the thumb and palm in, and the
    penetration fix stays smooth in time."""
    from tactiskill.data.dataset import TactiDexDataset
    from tactiskill.retarget.process import _hand_quality, process_sequence
    from tactiskill.retarget.retarget import HandSolution, _t

    ds = TactiDexDataset(synth_root)
    sid = _rh_sequence(ds)
    full_cfg = RetargetConfig(collision_model="full")
    full = process_sequence(ds, sid, full_cfg)
    sparse = process_sequence(ds, sid, RetargetConfig(collision_model="sparse", penetration_iters=40))
    kin = hand_kinematics("right", "full")
    obj = full.objects[full.hands["right"].object]
    sdf = ObjectSDF(trimesh.load(ds.object_mesh(full.hands["right"].object), force="mesh"))
    o_pos, o_rot = _t(obj.pos), _t(G.to_matrix(obj.quat))

    def measured(demo):
        h = demo.hands["right"]
        sol = HandSolution(h.wrist_pos, h.wrist_quat, h.q, h.tips, h.bodies)
        return _hand_quality(sol, h.human_tips, h.contact, sdf, o_pos, o_rot, kin, full_cfg)

    q_full, q_sparse = measured(full), measured(sparse)
    print("full", q_full, "sparse", q_sparse)
    assert q_full["max_penetration_mm"] <= 2.0 < q_sparse["max_penetration_mm"]
    assert np.percentile(np.abs(np.diff(full.hands["right"].q, axis=0)).max(1), 99) < 0.15  # rad per 60 Hz frame
    with pytest.raises(KeyError, match="collision_model"):
        hand_kinematics("right", "dense")


@pytest.mark.slow
def test_sample_culling_leaves_the_refinement_bit_identical(synth_root, monkeypatch):
    """The refinement looks up in the SDF only the surface samples that can matter (``_NearSet``);
    looking up every sample on every call must give the same solution to the last bit, while the
    culled run leaves most samples out."""
    from tactiskill.data.dataset import TactiDexDataset
    from tactiskill.retarget import surface as R
    from tactiskill.retarget.process import process_sequence

    ds = TactiDexDataset(synth_root)
    sid = _rh_sequence(ds)
    cfg = RetargetConfig(iters=60, refine_iters=30, penetration_iters=40, segment_weight=1.0, transfer_weight=1.0)
    looked_up, total = [], []
    culled_call = R._NearSet.__call__

    def counting(self, sdf, local):
        out = culled_call(self, sdf, local)
        looked_up.append(int((out != R.FAR).sum()))
        total.append(out.numel())
        return out

    monkeypatch.setattr(R._NearSet, "__call__", counting)
    culled = process_sequence(ds, sid, cfg)
    monkeypatch.setattr(R, "CULL", False)
    every = process_sequence(ds, sid, cfg)
    share = sum(looked_up) / sum(total)
    print(f"looked up {100 * share:.1f} % of {sum(total)} sample evaluations")
    assert share < 0.5
    for side, h in culled.hands.items():
        for field in ("q", "wrist_pos", "wrist_quat", "tips"):
            np.testing.assert_array_equal(getattr(h, field), getattr(every.hands[side], field), err_msg=field)


@pytest.mark.slow
def test_the_fingerprint_tells_the_inputs_and_the_references_apart(synth_root, tmp_path, monkeypatch):
    """``inputs`` hashes the cache keys (another config: another hash), ``references`` the cached arrays
    (the same arrays written again: the same hash; one number changed: another)."""
    from tactiskill.data.dataset import TactiDexDataset
    from tactiskill.retarget import process as P
    from tactiskill.retarget.cache import cache_key, cache_path, content_digest, fingerprint

    monkeypatch.setenv("TACTISKILL_CACHE", str(tmp_path / "cache"))
    ds = TactiDexDataset(synth_root)
    sid = _rh_sequence(ds)
    cheap, other = (RetargetConfig(iters=i, refine_iters=5, penetration_iters=5) for i in (20, 21))
    with pytest.raises(FileNotFoundError, match="not retargeted"):
        fingerprint(ds, [sid], cheap)
    for c in (cheap, other):
        P.load_or_process(ds, sid, c)
    a, b = fingerprint(ds, [sid], cheap), fingerprint(ds, [sid, sid], cheap)
    assert a == b and a["sequences"] == 1
    assert fingerprint(ds, [sid], other)["inputs"] != a["inputs"]
    path = cache_path(cache_key(ds, sid, cheap))
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    np.savez(path.with_suffix(".again.npz"), **arrays)
    assert content_digest(path.with_suffix(".again.npz")) == content_digest(path)
    name = next(k for k, v in arrays.items() if v.dtype.kind == "f" and v.size)
    arrays[name] = arrays[name].copy()
    arrays[name].flat[0] += 1e-12
    np.savez(path, **arrays)
    changed = fingerprint(ds, [sid], cheap)
    assert changed["references"] != a["references"] and changed["inputs"] == a["inputs"]


def test_an_unwritable_cache_is_named_before_any_retargeting(synth_root, tmp_path, monkeypatch):
    """A cache that cannot take entries (here under a regular file; a read-only mount alike) stops the
    run before the first sequence is retargeted, naming the folder and the way out."""
    from tactiskill.data.dataset import TactiDexDataset
    from tactiskill.retarget import process as P

    blocker = tmp_path / "not_a_dir"
    blocker.write_text("")
    monkeypatch.setenv("TACTISKILL_CACHE", str(blocker / "cache"))
    monkeypatch.setattr(P, "process_sequence", lambda *a, **k: pytest.fail("retargeted into an unwritable cache"))
    ds = TactiDexDataset(synth_root)
    with pytest.raises(PermissionError,
                       match=r"not_a_dir/cache/processed: the retargeting cache cannot be written.*TACTISKILL_CACHE"):
        P.process_missing(ds, list(ds.ids)[:2], RetargetConfig(iters=20), progress=False)


def test_parallel_processing_matches_in_process_and_fills_the_cache(synth_root, tmp_path, monkeypatch):
    from tactiskill.data.dataset import TactiDexDataset
    from tactiskill.retarget import process as P

    ds = TactiDexDataset(synth_root)
    ids = list(ds.ids)[:3]
    cheap = RetargetConfig(iters=20, refine_iters=5, penetration_iters=5)
    out = {}
    for workers in (1, 2):
        monkeypatch.setenv("TACTISKILL_CACHE", str(tmp_path / f"cache{workers}"))
        assert P.uncached(ds, ids, cheap) == ids
        rows = list(P.process_dataset(ds, cheap, ids, progress=False, workers=workers))
        assert [d.sequence_id for d, _, _ in rows] == ids and not any(hit for _, hit, _ in rows)
        assert P.uncached(ds, ids, cheap) == []
        out[workers] = [d for d, _, _ in rows]
        assert all(hit for _, hit, _ in P.process_dataset(ds, cheap, ids, progress=False, workers=workers))
    for a, b in zip(out[1], out[2]):
        for side in a.hands:
            np.testing.assert_allclose(a.hands[side].q, b.hands[side].q, atol=1e-5)
    # a sequence that cannot be processed is named
    monkeypatch.setenv("TACTISKILL_CACHE", str(tmp_path / "cache_bad"))
    with pytest.raises(Exception, match="no_such_sequence"):
        list(P.process_dataset(ds, cheap, [ids[0], "no_such_sequence"], progress=False, workers=2))
    # ... also when it fails inside a worker (the forked workers inherit the patched retargeting)
    real = P.process_sequence

    def fails_on_second(ds_, sid, cfg_=None, seq=None):
        if sid == ids[1]:
            raise FloatingPointError("refinement diverged")
        return real(ds_, sid, cfg_, seq)

    monkeypatch.setattr(P, "process_sequence", fails_on_second)
    with pytest.raises(RuntimeError, match=f"{ids[1]}.*refinement diverged"):
        P.process_missing(ds, ids, cheap, workers=2, progress=False)


def test_grasp_balance_needs_opposing_contacts_within_the_force_limits():
    """The friction-cone programme: a pinch holds, one side or an L (normals 90 degrees apart, mu = 1)
    does not, support from below holds only under the centre of mass, and the per-finger force limits
    (7 N, 13 N thumb) cap the weight a pinch can carry (friction 2 x 7 N)."""
    from tactiskill.retarget.grasp import GRAVITY, balance

    com = np.zeros(3)
    side = np.array([[0.02, 0, 0], [-0.02, 0, 0]])
    inward = np.array([[-1.0, 0, 0], [1.0, 0, 0]])
    w = 1.2 * 0.1 * GRAVITY
    assert balance(side, inward, ["thumb", "index"], com, w)
    assert not balance(side[:1], inward[:1], ["thumb"], com, w)
    assert not balance(np.array([[0.02, 0, 0], [0, 0, 0.02]]), np.array([[-1.0, 0, 0], [0, 0, -1.0]]),
                       ["thumb", "index"], com, w)
    assert balance(np.array([[0, 0, -0.02]]), np.array([[0, 0, 1.0]]), ["palm"], com, w)
    assert not balance(np.array([[0.03, 0, -0.02]]), np.array([[0, 0, 1.0]]), ["palm"], com, w)
    assert balance(side, inward, ["thumb", "index"], com, 13.5)  # under 2 x 7 N of friction
    assert not balance(side, inward, ["thumb", "index"], com, 14.5)
    # two contacts of one finger share its limit; the same contacts on two hands do not
    two = np.array([[0.02, 0, 0.01], [0.02, 0, -0.01], [-0.02, 0, 0.01], [-0.02, 0, -0.01]])
    n4 = np.repeat(inward, 2, axis=0)
    assert not balance(two, n4, ["index", "index", "thumb", "thumb"], com, 14.5)
    assert balance(two, n4, ["0:index", "1:index", "0:thumb", "1:thumb"], com, 14.5)


def test_grasp_capacity_is_the_largest_weight_held_and_the_share_follows_the_mass():
    """The capacity a frame's contacts hold, by hand: a pinch 2 x 7 N x mu = 14 N (friction carries it,
    one edge of each pyramid is vertical), the palm's support from below its 50 N limit, one side 0;
    a report of capacities gives the share of frames that hold 1.2 m g for any mass."""
    from tactiskill.retarget.grasp import GRAVITY, PALM_LIMIT, capacity, feasible_share

    com = np.zeros(3)
    side = np.array([[0.02, 0, 0], [-0.02, 0, 0]])
    inward = np.array([[-1.0, 0, 0], [1.0, 0, 0]])
    assert capacity(side, inward, ["thumb", "index"], com) == pytest.approx(14.0, abs=1e-6)
    assert capacity(np.array([[0, 0, -0.02]]), np.array([[0, 0, 1.0]]), ["palm"], com) == pytest.approx(PALM_LIMIT)
    assert capacity(side[:1], inward[:1], ["thumb"], com) == 0.0
    report = {"lift_frames": 3, "capacity_n": [1.0, 2.0, 3.0]}
    assert feasible_share(report, 0.1) == pytest.approx(2 / 3)  # 1.2 x 0.1 kg x g = 1.18 N
    assert feasible_share(report, 2.0 / (1.2 * GRAVITY)) == pytest.approx(2 / 3)  # exactly 2 N holds
    assert feasible_share(report, 0.3) == 0.0
    assert feasible_share({"lift_frames": 0, "capacity_n": []}, 0.1) is None
    assert feasible_share({"lift_frames": 5, "feasible_share": 0.4}, 0.1) == 0.4  # an older cached report


def test_human_contacts_find_the_pressing_segment_and_its_surface_point():
    """A thumb proximal segment pressing 1 cm off a box's +x face: that group alone presses, and its
    contact is the face point under it; far from the box, or under the force threshold, nothing does."""
    from tactiskill.data import layout as L
    from tactiskill.retarget.grasp import GROUPS, human_contacts

    box = trimesh.creation.box((0.06, 0.06, 0.06))
    t = 3
    kp = np.full((t, 21, 3), 0.5)  # every keypoint far from the box
    kp[:, 1] = [0.04, 0.005, 0.0]
    kp[:, 2] = [0.04, -0.005, 0.01]  # segment centre (0.04, 0, 0.005): 1 cm off the +x face
    force = np.zeros((t, L.NUM_CELLS))
    force[:, L.region_taxels("thumb_proximal")] = 0.5
    force[2] = 0.0
    pos, quat = np.zeros((t, 3)), np.tile([1.0, 0, 0, 0], (t, 1))
    press, point = human_contacts(force, kp, box, pos, quat, threshold=0.3, distance=0.04)
    assert press.shape == (t, GROUPS) and point.shape == (t, GROUPS, 3)
    assert press[:2].sum() == 2 and press[:2, 6].all() and not press[2].any()  # group 6: thumb proximal
    np.testing.assert_allclose(point[0, 6], [0.03, 0.0, 0.005], atol=1e-6)
    far, _ = human_contacts(force, kp + 0.05, box, pos, quat, threshold=0.3, distance=0.04)
    assert not far.any()
    # a segment threshold above the region's force drops the link, not a pad pressing as hard
    kp[:, 3], kp[:, 4] = [0.04, 0.0, -0.005], [0.04, 0.0, -0.015]  # the thumb's distal segment 1 cm off the same face
    force[:2, L.region_taxels("thumb_tip")] = 0.5
    region = float(force[0, L.region_taxels("thumb_proximal")].sum())  # N on the proximal segment
    strict, _ = human_contacts(force, kp, box, pos, quat, threshold=0.3, distance=0.04, segment_threshold=region + 0.1)
    loose, _ = human_contacts(force, kp, box, pos, quat, threshold=0.3, distance=0.04)
    assert loose[:2, 6].all() and not strict[:, 6].any()
    assert strict[:2, 0].all() and (strict[:, 0] == loose[:, 0]).all()  # group 0: the thumb pad
    # segment_regions: only the named regions' links may press (the pads always may); a wrong name is refused
    only_palm, _ = human_contacts(force, kp, box, pos, quat, threshold=0.3, distance=0.04, segment_regions=["palm"])
    only_thumb, _ = human_contacts(force, kp, box, pos, quat, threshold=0.3, distance=0.04, segment_regions=["thumb_proximal"])
    assert not only_palm[:, 6].any() and (only_palm[:, 0] == loose[:, 0]).all()
    assert (only_thumb == loose).all()
    with pytest.raises(ValueError, match="segment_regions: unknown \\['thumb_base'\\]"):
        human_contacts(force, kp, box, pos, quat, threshold=0.3, distance=0.04, segment_regions=["thumb_base"])
    from tactiskill.retarget.retarget import RetargetConfig

    with pytest.raises(ValueError, match="segment_regions: unknown \\['thumb_base'\\]"):  # at configuration already
        RetargetConfig(segment_regions=["thumb_base"])


@pytest.mark.slow
def test_segment_attraction_brings_pressing_links_to_the_human_contact_points(synth_root):
    """dataset.retarget.segment_weight / transfer_weight: the proximal links the human presses with end
    nearer the surface points the human presses (their nearest sample, mean over the pressing links) than
    with the pads-only refinement; the grasp report covers the lift frames."""
    from tactiskill.data.dataset import TactiDexDataset
    from tactiskill.retarget.grasp import feasible_share, human_contacts
    from tactiskill.retarget.kinematics import SEGMENT_LINKS, padded_index
    from tactiskill.retarget.process import process_sequence
    from tactiskill.retarget.retarget import _t
    from tactiskill.retarget.surface import object_frame

    ds = TactiDexDataset(synth_root)
    sid = _rh_sequence(ds)
    kin = hand_kinematics("right", "full")
    al = ds.align_sequence(ds[sid])
    gaps = {}
    for w in (0.0, 1.0):
        demo = process_sequence(ds, sid, RetargetConfig(iters=60, refine_iters=40, penetration_iters=40,
                                                        segment_weight=w, transfer_weight=w))
        h, name = demo.hands["right"], demo.hands["right"].object
        obj = demo.objects[name]
        press, goal = human_contacts(al.hands["right"].taxel_force, al.hands["right"].keypoints,
                                     trimesh.load(ds.object_mesh(name), force="mesh"), obj.pos, obj.quat, 0.3, 0.04)
        press &= np.c_[h.contact, np.ones((len(press), press.shape[1] - 5), bool)]  # pads: where refined
        assert press.any()
        with torch.no_grad():
            _, _, samples = kin.world_points(_t(h.q), _t(h.wrist_pos), _t(G.to_matrix(h.wrist_quat)))
            local = object_frame(samples, _t(obj.pos), _t(G.to_matrix(obj.quat)))
        groups = padded_index([*kin.pad_index, *kin.group_index([g for g, _, _ in SEGMENT_LINKS])])
        d = torch.linalg.norm(local[:, groups] - _t(goal[:, :, None]), dim=-1).amin(-1).numpy()
        gaps[w] = [round(float(d[press[:, g], g].mean()), 4) if press[:, g].any() else None for g in range(len(groups))]
        grasp = demo.grasp[name]["after"]
        assert grasp["lift_frames"] == int((obj.pos[:, 2] - obj.pos[0, 2] >= 0.01).sum()) > 0
        assert len(grasp["capacity_n"]) == grasp["lift_frames"] and 0.0 <= feasible_share(grasp, obj.mass) <= 1.0
    print("mean gap to the human contact per group (m), pads then links", gaps)
    links = [g for g in range(5, len(gaps[0.0])) if gaps[0.0][g] is not None]
    assert links
    assert np.mean([gaps[1.0][g] for g in links]) < 0.8 * np.mean([gaps[0.0][g] for g in links])


def test_oppose_pulls_the_thumb_pad_across_and_holds_the_fingers():
    """The opposition step on the real hand model: a box among the fingertips of a half-closed hand; the
    thumb's pad ends much nearer the point across from the pressing fingers, which barely move."""
    from tactiskill.retarget.opposition import across_goal, oppose, thumb_pull
    from tactiskill.retarget.retarget import _optimise, _Params
    from tactiskill.retarget.surface import object_frame

    kin = hand_kinematics("right", "full")
    prm = _Params(kin, torch.zeros(1, 3), torch.eye(3)[None], (kin.lower + 0.5 * (kin.upper - kin.lower))[None])
    with torch.no_grad():
        _, tips, samples = prm.points()
    o_p, o_r = tips[0].mean(0)[None], torch.eye(3)[None]
    sdf = ObjectSDF(trimesh.creation.box([0.03, 0.03, 0.03]), resolution=0.002)
    active, force = np.array([True, True, True, True, False]), np.array([8.0, 4.0, 4.0, 3.0, 0.0])
    goal = across_goal(kin, sdf, samples, o_p, o_r, active, force)
    before = float(thumb_pull(kin, object_frame(samples, o_p, o_r), goal).sqrt())
    out = oppose(kin, sdf, prm.points, lambda: torch.zeros(()), lambda f: _optimise(prm, f, 80, 0.02), o_p, o_r,
                 active, force, 1.0)
    assert torch.equal(out, goal)
    with torch.no_grad():
        _, tips_after, samples_after = prm.points()
    after = float(thumb_pull(kin, object_frame(samples_after, o_p, o_r), goal).sqrt())
    moved = torch.linalg.norm(tips_after - tips, dim=-1)[0]
    assert before > 0.04 and after < 0.4 * before, (before, after)
    assert float(moved[1:4].max()) < 0.01 < float(moved[0]), moved  # the pressing fingers held, the thumb moved
    inactive = active.copy()
    inactive[0] = False  # an idle thumb: no opposition, nothing optimised
    assert oppose(kin, sdf, prm.points, lambda: torch.zeros(()), lambda f: 1 / 0, o_p, o_r, inactive, force, 1.0) is None

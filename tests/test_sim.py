"""tactiskill.sim: the Inspire hand model against the fact sheet (shared/reference/inspire_hand.md), the scene
builder, object meshes, the batched backend and the quaternion geometry."""

import math

import mujoco
import numpy as np
import pytest
import torch
import trimesh

from tactiskill.sim import objects as O
from tactiskill.sim.inspire import hand_spec, rpy_to_quat
from tactiskill.sim.inspire import tables as T
from tactiskill.sim.objects import MeshError, ObjectSpec
from tactiskill.sim.physics import (MujocoBackend, add_actuator_force_sensor, add_frame_pos_sensor,
                                    add_net_contact_sensor, net_contact_force, sensor_adr)
from tactiskill.sim.scene import SceneConfig, add_object, build_scene


# §1.2 limits, written out again here so a typo in tables.py cannot pass silently.
SHEET_LIMITS = {
    "thumb_proximal_yaw_joint": (0.0, 1.308),
    "thumb_proximal_pitch_joint": (0.0, 0.6),
    "thumb_intermediate_joint": (0.0, 0.8),
    "thumb_distal_joint": (0.0, 0.4),
    **{f"{f}_proximal_joint": (0.0, 1.47) for f in ("index", "middle", "ring", "pinky")},
    **{f"{f}_intermediate_joint": (-0.04545, 1.56) for f in ("index", "middle", "ring", "pinky")},
}

# §1.7 FK checks (mm, base frame). q = 0 means intermediate joints at their mimic value -0.04545.
SHEET_TIPS_Q0 = {
    "right": {"index": (1.1, 29.0, 213.7), "middle": (1.0, 7.0, 217.1), "ring": (0.9, -16.3, 213.5),
              "pinky": (1.3, -38.7, 203.7), "thumb": (43.8, 112.7, 118.6)},
    "left": {"index": (1.1, -29.0, 213.7), "middle": (1.0, -7.0, 217.1), "ring": (0.9, 16.3, 213.5),
             "pinky": (1.3, 38.7, 203.7), "thumb": (33.1, -115.1, 118.9)},
}
SHEET_THUMB_CLOSED = {"right": (20.5, 20.4, 151.4), "left": (20.5, -20.8, 151.8)}
SHEET_FIST = {"index": (37.9, 24.7, 92.8), "middle": (38.2, 7.0, 90.3), "ring": (37.9, -10.0, 92.9),
              "pinky": (36.7, -27.7, 99.4)}

# Appendix A quaternions (w x y z), a sample of both tables.
APPENDIX_QUATS = {
    ("right", "thumb_proximal_pitch_joint"): (0.099684, 0.099685, 0.700046, 0.700044),
    ("right", "ring_proximal_joint"): (0.026193, 0.999657, 0.0, 0.0),
    ("left", "thumb_proximal_pitch_joint"): (0.704571, -0.704573, -0.059817, 0.059817),
    ("left", "pinky_proximal_joint"): (0.998630, 0.052336, 0.0, 0.0),
}


def _rot(rpy):
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def _axis_angle(axis, q):
    k = np.asarray(axis, float)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(q) * kx + (1 - math.cos(q)) * kx @ kx


def urdf_fk(side, q):
    """Plain URDF forward kinematics from the tables: tip positions in the base frame (m)."""
    frames = {"hand_base_link": (_rot(T.BASE_RPY[side]), np.zeros(3))}
    for row in T.joint_rows(side):
        rp, pp = frames[row.parent]
        r = rp @ _rot(row.rpy) @ _axis_angle(row.axis, q[row.name])
        frames[row.child] = (r, pp + rp @ np.asarray(row.xyz))
    tips = {}
    for f, off in T.tip_offsets(side).items():
        r, p = frames[T.TIP_PARENT[f]]
        tips[f] = p + r @ np.asarray(off)
    return tips


def _set_q(model, data, q):
    for name, v in q.items():
        data.joint(name).qpos = v
    mujoco.mj_kinematics(model, data)


@pytest.mark.parametrize("side", ["right", "left"])
def test_fingertip_sites_match_urdf_fk_at_random_configs(side):
    model = hand_spec(side).compile()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = {n: rng.uniform(lo, hi) for n, (lo, hi) in SHEET_LIMITS.items()}
        _set_q(model, data, q)
        ref = urdf_fk(side, q)
        for f in T.FINGERS:
            err = np.linalg.norm(data.site(f"{f}_tip").xpos - ref[f])
            assert err < 1e-3, (side, f, err)


@pytest.mark.parametrize("side", ["right", "left"])
def test_tip_positions_match_sheet_checks(side):
    model = hand_spec(side).compile()
    data = mujoco.MjData(model)
    q0 = {f"{f}_intermediate_joint": -0.04545 for f in ("index", "middle", "ring", "pinky")}
    _set_q(model, data, q0)
    for f, ref in SHEET_TIPS_Q0[side].items():
        assert np.linalg.norm(data.site(f"{f}_tip").xpos * 1e3 - ref) < 1.0, (side, f)
    _set_q(model, data, {"thumb_proximal_yaw_joint": 1.308, "thumb_proximal_pitch_joint": 0.6,
                         "thumb_intermediate_joint": 0.8, "thumb_distal_joint": 0.4})
    assert np.linalg.norm(data.site("thumb_tip").xpos * 1e3 - SHEET_THUMB_CLOSED[side]) < 1.0
    if side == "right":
        fist = {}
        for f in SHEET_FIST:
            fist[f"{f}_proximal_joint"] = 1.47
            fist[f"{f}_intermediate_joint"] = 1.06399 * 1.47 - 0.04545
        _set_q(model, data, fist)
        for f, ref in SHEET_FIST.items():
            assert np.linalg.norm(data.site(f"{f}_tip").xpos * 1e3 - ref) < 1.0, f


@pytest.mark.parametrize("side", ["right", "left"])
@pytest.mark.parametrize("actuation", ["independent", "coupled"])
def test_joint_names_and_limits_equal_sheet(side, actuation):
    model = hand_spec(side, actuation).compile()
    names = [model.joint(i).name for i in range(model.njnt)]
    assert sorted(names) == sorted(SHEET_LIMITS)
    for n, (lo, hi) in SHEET_LIMITS.items():
        np.testing.assert_allclose(model.joint(n).range, (lo, hi), atol=1e-9)
        assert model.jnt_limited[model.joint(n).id]
    assert model.nu == (12 if actuation == "independent" else 6)
    assert model.opt.timestep == pytest.approx(1 / 120)
    np.testing.assert_allclose(model.dof_damping, 0.5)


def test_coupled_actuators_are_in_real_order():
    model = hand_spec("right", "coupled").compile()
    targets = [model.joint(model.actuator_trnid[i, 0]).name for i in range(model.nu)]
    assert targets == ["pinky_proximal_joint", "ring_proximal_joint", "middle_proximal_joint",
                       "index_proximal_joint", "thumb_proximal_pitch_joint", "thumb_proximal_yaw_joint"]


@pytest.mark.parametrize("key,quat", APPENDIX_QUATS.items())
def test_joint_quaternions_match_appendix(key, quat):
    side, joint = key
    row = next(r for r in T.joint_rows(side) if r.name == joint)
    q = rpy_to_quat(row.rpy)
    assert min(np.abs(q - quat).max(), np.abs(q + quat).max()) < 2e-5


@pytest.mark.parametrize("side", ["right", "left"])
def test_coupled_variant_drives_mimic_joints_to_sheet_ratios(side):
    model = hand_spec(side, "coupled").compile()
    data = mujoco.MjData(model)
    data.ctrl[:] = [0.7, 0.9, 1.1, 1.3, 0.45, 0.8]
    for _ in range(240):
        mujoco.mj_step(model, data)
    for f in ("index", "middle", "ring", "pinky"):
        p = data.joint(f"{f}_proximal_joint").qpos[0]
        i = data.joint(f"{f}_intermediate_joint").qpos[0]
        assert p > 0.6
        assert i == pytest.approx(1.06399 * p - 0.04545, abs=5e-3), f
    p = data.joint("thumb_proximal_pitch_joint").qpos[0]
    assert p == pytest.approx(0.45, abs=0.01)
    assert data.joint("thumb_intermediate_joint").qpos[0] == pytest.approx(1.334 * p, abs=5e-3)
    assert data.joint("thumb_distal_joint").qpos[0] == pytest.approx(0.667 * p, abs=5e-3)


def test_pd_step_response_reaches_target_within_half_a_second():
    """A 0.8 rad step on the index MCP settles within 0.02 rad in 0.5 s (60 control steps)."""
    model = hand_spec("right").compile()
    data = mujoco.MjData(model)
    data.ctrl[model.actuator("act_index_proximal_joint").id] = 0.8
    traj = []
    for _ in range(60):
        mujoco.mj_step(model, data, nstep=2)
        traj.append(data.joint("index_proximal_joint").qpos[0])
    traj = np.array(traj)
    assert abs(traj[-1] - 0.8) < 0.02
    assert traj.max() < 0.8 + 0.02  # no overshoot beyond tolerance
    assert abs(traj[5] - 0.8) > 0.3  # and it is a real servo, not a teleport


@pytest.mark.parametrize("mass", [0.1, 0.3, 1.0])
def test_touch_pads_read_weight_of_object_on_upturned_hand(mass):
    """The 16 touch pads of a hand holding a plate on its upturned palm sum to the plate's weight (3 %)."""
    spec = hand_spec("right")
    spec.body("base").quat = rpy_to_quat((0.0, -math.pi / 2, 0.0))  # palm normal (+x) -> world +z
    box = trimesh.creation.box([0.05, 0.07, 0.012])
    add_object(spec, ObjectSpec("plate", box, mass=mass, pos=(-0.07, 0.0, 0.04)))
    model = spec.compile()
    data = mujoco.MjData(model)
    for _ in range(240):
        mujoco.mj_step(model, data)
    touch = sum(data.sensor(f"touch_{p}").data[0] for p in T.PADS)
    weight = mass * 9.81
    assert abs(touch - weight) < 0.03 * weight, (touch, weight)
    assert np.linalg.norm(data.body("plate").cvel) < 1e-2  # at rest


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("TACTISKILL_CACHE", str(tmp_path / "cache"))


def _cube(name="cube", pos=(0.0, -0.15, 0.025), mass=0.1):
    return ObjectSpec(name, trimesh.creation.box([0.05, 0.05, 0.05]), mass=mass, pos=pos)


def _scene(hands=("right",), objs=None):
    down = tuple(rpy_to_quat((0.0, np.pi / 2, 0.0)))
    init = {s: ((-0.12, -0.15 if s == "right" else 0.15, 0.085), down) for s in hands}
    objs = objs if objs is not None else [_cube()]
    return build_scene(SceneConfig(hands=hands, objects=objs, hand_init=init)).compile()


def test_bimanual_scene_is_prefixed_and_complete():
    model = _scene(("right", "left"), [_cube(), _cube("cube2", (0.0, 0.15, 0.025))])
    for p in ("rh_", "lh_"):
        assert model.body(p + "base").id > 0
        assert model.site(p + "index_tip").id >= 0
        assert model.sensor(p + "touch_thumb_tip").id >= 0
        assert model.joint(p + "wrist_free").type == mujoco.mjtJoint.mjJNT_FREE
    assert model.nu == 2 * (12 + 6)
    assert model.nmocap == 2
    # wrist servos are bounded
    wrist = [i for i in range(model.nu) if "wrist" in model.actuator(i).name]
    assert len(wrist) == 12 and all(model.actuator_forcelimited[wrist])
    assert np.all(np.isfinite(model.actuator_forcerange[wrist]))


def test_wrist_servo_tracks_target_but_is_force_bounded():
    model = _scene(objs=[])
    data = mujoco.MjData(model)
    mid = model.body("rh_wrist_target").mocapid[0]
    goal = data.mocap_pos[mid] + [0.05, 0.0, 0.02]
    data.mocap_pos[mid] = goal
    for _ in range(120):
        mujoco.mj_step(model, data)
    assert np.linalg.norm(data.body("rh_base").xpos - goal) < 2e-3
    # a target 1 m away cannot be reached in 0.1 s: the force is clipped at the limit
    data.mocap_pos[mid] = goal + [1.0, 0.0, 0.0]
    mujoco.mj_step(model, data)
    a = model.actuator("rh_wrist_x").id  # x, y, z servos act along the (rotated) target frame's axes
    assert np.abs(data.actuator_force[a:a + 3]).max() == pytest.approx(model.actuator_forcerange[a, 1])


def test_object_mass_and_inertia_come_from_the_mesh():
    mesh = trimesh.creation.box([0.04, 0.06, 0.08])
    model = build_scene(SceneConfig(objects=[ObjectSpec("b", mesh, density=500.0, pos=(0, 0, 0.05))])).compile()
    b = model.body("b")
    assert b.mass[0] == pytest.approx(500.0 * 0.04 * 0.06 * 0.08, rel=1e-6)
    ixx = b.mass[0] / 12 * (0.06**2 + 0.08**2)
    assert sorted(model.body_inertia[b.id]) == pytest.approx(sorted([ixx, b.mass[0] / 12 * (0.04**2 + 0.08**2),
                                                                      b.mass[0] / 12 * (0.04**2 + 0.06**2)]), rel=1e-5)


def test_concave_mesh_is_decomposed_once_and_cached(monkeypatch):
    mug = trimesh.creation.annulus(0.03, 0.04, 0.08)
    spec = ObjectSpec("mug", mug, mass=0.2, pos=(0.0, 0.0, 0.04))
    parts = O.prepare(spec).hulls
    assert len(parts) > 1
    assert all(len(v) <= spec.max_hull_vertices + 4 for v, _ in parts)
    calls = []
    import coacd

    monkeypatch.setattr(coacd, "run_coacd", lambda *a, **k: calls.append(1) or [])
    again = O.prepare(spec).hulls
    assert not calls and len(again) == len(parts)
    # a different mesh (other content) misses the cache and would decompose again
    O.prepare(ObjectSpec("mug2", trimesh.creation.annulus(0.03, 0.045, 0.08), mass=0.2))
    assert calls


def test_bad_meshes_get_clear_errors(tmp_path):
    open_mesh = trimesh.creation.box([0.05, 0.05, 0.05])
    open_mesh.update_faces(np.arange(len(open_mesh.faces) - 2))
    with pytest.raises(MeshError, match="'lid'.*not watertight"):
        O.prepare(ObjectSpec("lid", open_mesh, mass=0.1))
    flat = trimesh.Trimesh(vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]],
                           faces=[[0, 1, 2], [1, 3, 2], [0, 2, 1], [1, 2, 3]], process=False)
    with pytest.raises(MeshError, match="watertight|zero"):
        O.prepare(ObjectSpec("flat", flat, mass=0.1))
    bad = tmp_path / "broken.obj"
    bad.write_text("this is not an obj file\nv 1 2\n")
    with pytest.raises(MeshError, match="broken.obj"):
        O.prepare(ObjectSpec("broken", bad, mass=0.1))
    with pytest.raises(MeshError, match="missing.stl.*does not exist"):
        O.prepare(ObjectSpec("missing", tmp_path / "missing.stl", mass=0.1))


def test_backend_steps_all_worlds_like_persistent_mjdata():
    """Each world follows its own ctrl, mocap target and external wrench exactly as a persistent MjData
    stepped by hand would, given the same solver warm start (rollout starts each env step cold)."""
    init = {"right": ((-0.12, -0.15, 0.085), tuple(rpy_to_quat((0.0, np.pi / 2, 0.0))))}
    spec = build_scene(SceneConfig(hands=("right",), objects=[_cube()], hand_init=init))
    add_frame_pos_sensor(spec, "rh_index_tip")
    add_frame_pos_sensor(spec, "cube")
    add_actuator_force_sensor(spec, spec.actuators[0].name)
    model = spec.compile()
    n = 5
    backend = MujocoBackend(model, n, substeps=2, num_threads=2)
    refs = [mujoco.MjData(model) for _ in range(n)]
    ctrl = np.linspace(0.2, 0.8, n)[:, None] * model.actuator_ctrlrange[:, 1][None]
    ctrl[:, [model.actuator(i).name.startswith("rh_wrist") for i in range(model.nu)]] = 0.0
    xfrc = np.zeros((n, model.nbody, 6))
    xfrc[:, model.body("cube").id, 2] = np.linspace(0.0, 2.0, n)  # world 4 lifts the cube off the table
    backend.set_xfrc(xfrc)
    mocap = model.body("rh_wrist_target").mocapid[0]
    for d, x in zip(refs, xfrc):
        mujoco.mj_forward(model, d)
        d.xfrc_applied[:] = x
    for _ in range(30):
        mpos = backend.mocap_pos.copy()
        mpos[:, mocap, 2] += 0.001 * np.arange(n)  # each world's wrist target rises at its own rate
        backend.step(ctrl, mocap_pos=mpos)
        for i, d in enumerate(refs):
            d.ctrl[:], d.mocap_pos[:] = ctrl[i], mpos[i]
            d.qacc_warmstart[:] = 0.0
            mujoco.mj_step(model, d, nstep=2)
    np.testing.assert_allclose(backend.qpos, np.stack([d.qpos for d in refs]), atol=1e-9)
    np.testing.assert_allclose(backend.sensordata, np.stack([d.sensordata for d in refs]), atol=1e-7)
    assert len({round(float(z), 4) for z in backend.qpos[:, model.joint("cube_free").qposadr[0] + 2]}) > 1
    adr = sensor_adr(model, ["pos_rh_index_tip", "pos_cube", f"frc_{model.actuator(0).name}"])
    np.testing.assert_allclose(backend.sensordata[:, adr[0]:adr[0] + 3], [d.site_xpos[model.site("rh_index_tip").id]
                                                                        for d in refs], atol=1e-6)
    np.testing.assert_allclose(backend.sensordata[:, adr[2]], [d.actuator_force[0] for d in refs], atol=1e-4)
    np.testing.assert_allclose(backend.data(3).qpos, backend.qpos[3])


def test_backend_resets_a_subset_of_worlds():
    model = _scene()
    backend = MujocoBackend(model, 4)
    for _ in range(10):
        backend.step(np.full((4, model.nu), 0.2))
    before = backend.qpos.copy()
    q = np.tile(model.qpos0, (2, 1))
    adr = model.joint("cube_free").qposadr[0]
    q[:, adr:adr + 3] = [[0.0, -0.15, 0.3], [0.05, -0.15, 0.3]]
    backend.reset([1, 3], qpos=q, qvel=np.zeros((2, model.nv)))
    np.testing.assert_allclose(backend.qpos[[0, 2]], before[[0, 2]])
    np.testing.assert_allclose(backend.qpos[[1, 3], adr + 2], 0.3)
    with pytest.raises(ValueError, match="qpos must have shape"):
        backend.reset([0], qpos=np.zeros((1, 3)))
    with pytest.raises(ValueError, match="qvel contains NaN"):
        backend.reset([0], qvel=np.full((1, model.nv), np.nan))


@pytest.mark.parametrize("hands", [("right",), ("right", "left")])
def test_blow_up_in_one_world_is_reported_and_contained(hands):
    objs = [_cube()] + ([_cube("cube2", (0.0, 0.15, 0.025))] if len(hands) == 2 else [])
    model = _scene(hands, objs)
    backend = MujocoBackend(model, 4, num_threads=2)
    ctrl = np.zeros((4, model.nu))
    for _ in range(5):
        assert not backend.step(ctrl).any()
    healthy = backend.data(0)
    backend.qvel[2] = 1e12  # force a blow-up in world 2
    bad = backend.step(ctrl)
    assert bad.tolist() == [False, False, True, False]
    assert "diverged" in backend.bad_reason[2]
    assert np.all(np.isfinite(backend.qpos)) and np.all(np.isfinite(backend.qvel))
    healthy.ctrl[:] = 0
    mujoco.mj_step(model, healthy, nstep=2)
    np.testing.assert_allclose(backend.qpos[0], healthy.qpos, atol=1e-7)
    assert not backend.step(ctrl).any()  # the flag clears; the world keeps stepping


def test_net_contact_sensor_balances_gravity_and_matches_contact_forces():
    init = {"right": ((-0.12, -0.15, 0.085), tuple(rpy_to_quat((0.0, np.pi / 2, 0.0))))}
    spec = build_scene(SceneConfig(hands=("right",), objects=[_cube(pos=(0.3, 0.3, 0.0255))], hand_init=init))
    add_net_contact_sensor(spec, "cube")
    model = spec.compile()
    adr = model.sensor("netforce_cube").adr[0]
    backend = MujocoBackend(model, 2)
    for _ in range(60):
        backend.step()
    f = net_contact_force(backend.sensordata, [adr])  # [2, 1, 3]
    np.testing.assert_allclose(f[:, 0], [[0, 0, 0.981]] * 2, atol=2e-3)
    # the same net force summed by hand over the cube's contacts (world frame, force on the cube)
    d, f6, manual = backend.data(0), np.zeros(6), np.zeros(3)
    cube = model.body("cube").id
    for c in range(d.ncon):
        con = d.contact[c]
        mujoco.mj_contactForce(model, d, c, f6)
        fw = con.frame.reshape(3, 3).T @ f6[:3]
        manual += fw if model.geom_bodyid[con.geom2] == cube else -fw if model.geom_bodyid[con.geom1] == cube else 0
    assert d.ncon > 0
    np.testing.assert_allclose(f[0, 0], manual, atol=1e-9)


def test_torch_quaternion_helpers_match_the_numpy_geometry():
    from tactiskill.sim import geometry as G
    from tactiskill.sim.geometry import quat_from_rotvec, quat_mul

    g = torch.Generator().manual_seed(0)
    a, b = torch.randn(7, 2, 4, generator=g, dtype=torch.float64), torch.randn(7, 2, 4, generator=g, dtype=torch.float64)
    np.testing.assert_allclose(quat_mul(a, b).numpy(), G.mul(a.numpy(), b.numpy()), atol=1e-12)
    v = torch.randn(6, 3, generator=g, dtype=torch.float64)
    theta = np.linalg.norm(v.numpy(), axis=-1)
    np.testing.assert_allclose(quat_from_rotvec(v).numpy(), G.from_axis_angle(v.numpy() / theta[:, None], theta),
                               atol=1e-12)
    np.testing.assert_allclose(quat_from_rotvec(torch.zeros(1, 3)).numpy(), [[1.0, 0.0, 0.0, 0.0]])


def _textured_cube_obj(path, size=0.05):
    """A closed cube whose every face has its own texture coordinates: a loader splits its vertices at the
    UV seams (24 vertices for 8 corners), as in a textured scan."""
    c = [(x, y, z) for x in (0, size) for y in (0, size) for z in (0, size)]
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    lines = [f"v {x} {y} {z}" for x, y, z in c]
    faces = []
    for q, quad in enumerate(quads):
        base = 4 * q
        lines += [f"vt {0.1 * q + u} {v}" for u, v in ((0, 0), (0.09, 0), (0.09, 0.09), (0, 0.09))]
        a, b, cc, d = (i + 1 for i in quad)
        faces += [f"f {a}/{base + 1} {b}/{base + 2} {cc}/{base + 3}", f"f {a}/{base + 1} {cc}/{base + 3} {d}/{base + 4}"]
    path.write_text("\n".join(lines + faces) + "\n")
    return path


def test_a_textured_obj_is_welded_at_its_seams_and_loads_like_its_stl(tmp_path):
    obj = O.load_mesh(_textured_cube_obj(tmp_path / "cube.obj"))
    assert obj.is_watertight and obj.volume == pytest.approx(0.05 ** 3, rel=1e-6)
    trimesh.creation.box([0.05, 0.05, 0.05]).export(tmp_path / "cube.stl")
    assert O.load_mesh(tmp_path / "cube.stl").volume == pytest.approx(obj.volume, rel=1e-6)


def test_per_axis_scale_and_a_named_defect(tmp_path):
    box = trimesh.creation.box([1.0, 1.0, 1.0])
    box.export(tmp_path / "mm.ply")
    scaled = O.load_mesh(tmp_path / "mm.ply", scale=[0.04, 0.02, 0.01])  # e.g. a scan in other units per axis
    np.testing.assert_allclose(scaled.extents, [0.04, 0.02, 0.01], rtol=1e-9)
    open_box = trimesh.Trimesh(box.vertices, box.faces[:-1])  # one triangle missing
    open_box.export(tmp_path / "open.stl")
    with pytest.raises(MeshError, match=r"not watertight \(3 open edges, 0 non-manifold edges, 0 degenerate faces\)"):
        O.load_mesh(tmp_path / "open.stl")
    with pytest.raises(MeshError, match="scale must be positive"):
        O.load_mesh(tmp_path / "mm.ply", scale=[1.0, -1.0, 1.0])

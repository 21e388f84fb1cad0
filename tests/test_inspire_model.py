"""The Inspire hand model against the fact sheet (shared/reference/inspire_hand.md)."""

import math

import mujoco
import numpy as np
import pytest
import trimesh

from tactiskill.envs.inspire import hand_spec, rpy_to_quat
from tactiskill.envs.inspire import tables as T
from tactiskill.envs.objects import ObjectSpec
from tactiskill.envs.scene import add_object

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


@pytest.mark.parametrize("mass", [0.1, 0.3])
def test_touch_pads_read_weight_of_object_on_upturned_hand(mass):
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
    assert abs(touch - weight) < 0.1 * weight, (touch, weight)
    assert np.linalg.norm(data.body("plate").cvel) < 1e-2  # at rest

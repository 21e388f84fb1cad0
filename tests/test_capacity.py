"""The grasp capacity of simulated contacts and of a rollout's static grasps (tactiskill/evaluation/capacity.py)."""

import mujoco
import numpy as np
import pytest

from tactiskill.evaluation.capacity import CapacityProbe, hand_body_groups, sim_contacts
from tactiskill.retarget.grasp import capacity
from tactiskill.sim.scene import HAND_PREFIX

R, L = HAND_PREFIX["right"], HAND_PREFIX["left"]


def _pinch(thumb_x: float = -0.0295, index_x: float = 0.0295, far_x: float | None = None):
    """A 5 cm free cube at the origin, pressed 0.5 mm deep from -x by a right thumb pad and from +x by a right
    index pad (mocap boxes 1 cm thick), on a table; optionally a left index pad ``far_x`` off +x (a margin
    of 1 cm makes MuJoCo report the gap as a contact)."""
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.2, 0.2, 0.01], pos=[0, 0, -0.035])
    obj = spec.worldbody.add_body(name="obj", pos=[0, 0, 0])
    obj.add_freejoint()
    obj.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.025] * 3, mass=0.1)
    pads = [(f"{R}thumb_distal", thumb_x), (f"{R}index_distal", index_x)]
    if far_x is not None:
        pads.append((f"{L}index_distal", far_x))
    for name, x in pads:
        b = spec.worldbody.add_body(name=name, mocap=True, pos=[x, 0, 0])
        b.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.005, 0.01, 0.01], margin=0.01)
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return m, d, m.body("obj").id


def test_simulated_contacts_push_into_the_object_and_name_each_finger():
    m, d, obj = _pinch(far_x=0.036)
    groups = hand_body_groups(m, [R, L])
    assert groups[m.body(f"{R}thumb_distal").id] == "0:thumb" and groups[m.body(f"{L}index_distal").id] == "1:index"
    pts, nrm, grp = sim_contacts(m, d, obj, groups)
    assert set(grp) == {"0:thumb", "0:index"}  # the table is no hand; the left pad's 6 mm gap is past 1 mm
    for p, n, g in zip(pts, nrm, grp):
        np.testing.assert_allclose(n, [-np.sign(p[0]), 0, 0], atol=1e-6, err_msg=g)  # inward, across the face
        assert abs(p[0]) == pytest.approx(0.025, abs=1e-3)
    # the pinch through the centre holds what friction (mu = 1) on the two pads' capped normals holds: 7 + 7 N
    assert capacity(pts, nrm, grp, d.xipos[obj]) == pytest.approx(14.0, abs=1e-3)
    # one pad alone holds nothing
    m1, d1, obj1 = _pinch(thumb_x=-0.05)
    pts1, nrm1, grp1 = sim_contacts(m1, d1, obj1, hand_body_groups(m1, [R]))
    assert set(grp1) == {"0:index"} and capacity(pts1, nrm1, grp1, d1.xipos[obj1]) == 0.0


@pytest.mark.slow
def test_the_probe_scores_a_reference_as_the_retargeting_report_does(synth_root):
    """The probe, given a processed demo's reference posture in the env's joint order, finds the capacities
    the retargeting's own feasibility report stored for it."""
    import trimesh

    from tactiskill.data.dataset import TactiDexDataset
    from tactiskill.retarget.grasp import lift_frames
    from tactiskill.retarget.process import load_or_process
    from tactiskill.retarget.retarget import RetargetConfig
    from tactiskill.sim.inspire import joint_names

    ds = TactiDexDataset(synth_root)
    checked = 0
    for sid in ds.ids:
        demo, _ = load_or_process(ds, sid, RetargetConfig())
        if len(demo.hands) != 1:
            continue
        side, hand = next(iter(demo.hands.items()))
        report = demo.grasp.get(hand.object, {}).get("after", {})
        if not report.get("lift_frames"):
            continue
        obj = demo.objects[hand.object]
        frames = np.flatnonzero(lift_frames(obj.pos))
        probe = CapacityProbe([side], str(synth_root / obj.mesh),
                              trimesh.load(synth_root / obj.mesh, force="mesh").center_mass)
        q_env = hand.q[:, [list(demo.joint_names).index(j) for j in joint_names()]]
        caps = probe.capacity(q_env[frames, None], hand.wrist_pos[frames, None], hand.wrist_quat[frames, None],
                              obj.pos[frames], obj.quat[frames])
        np.testing.assert_allclose(caps, report["capacity_n"], atol=1e-3, err_msg=sid)
        checked += 1
        break  # one sequence is enough (each costs a retargeting when not cached)
    assert checked, "no single-hand sequence with lift frames in the fixture"

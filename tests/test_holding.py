"""A hand that holds, on three sequences of the default synthetic data: the cube of pick_place_00000 and the
bottle of shake_00056 (right hand), the can of shake_00047 (left hand), with the default (stiff) wrist.

(a) On an object pinned at a lift frame, each finger the human presses with reaches its force target under
    the force base (F_human, capped at the real hand's per-finger limit) within 0.3 s and stays there; the
    PD replay of the posture does not; the replay of the command reference (the default) presses, and
    with FORCE_SET no finger stays above its limit. (b) Lifting the wrist 10 cm from the lift, the cube
    holds its own mass, the bottle and the can twice theirs, without slipping, under the force base and
    under the replay of the command reference. The Σ touch = m·g check on the upturned hand is in
    test_sim.py."""

import numpy as np
import pytest
import torch
from torchrl.envs import ExplorationType, set_exploration_type

from tactiskill import keys as K
from tactiskill.config import compose_config
from tactiskill.data.default import DEFAULT_SEED
from tactiskill.envs.factory import make_env
from tactiskill.policies.factory import base_only, build_policy
from tactiskill.sim.scene import HAND_PREFIX

pytestmark = pytest.mark.slow  # retargets three sequences (~1-2 min)

SEQUENCES = {"right": {"pick_place_00000": 1.0, "shake_00056": 2.0}, "left": {"shake_00047": 2.0}}  # id -> mass factor
CONTROL_HZ = 60


@pytest.fixture(scope="module")
def lift_root(tmp_path_factory):
    from tactiskill.data.synthetic.generate import generate_synthetic

    root = tmp_path_factory.mktemp("lifts")
    ids = [sid for per_side in SEQUENCES.values() for sid in per_side]
    stats = generate_synthetic(root, 0, seed=DEFAULT_SEED, workers=1, quiet=True,
                               indices=[int(sid.rsplit("_", 1)[1]) for sid in ids])
    assert stats["accepted"] == len(ids)
    return root


DEPTH = ("dataset.retarget.depth_gain=0.04",)  # the command reference of retarget/depth.py (the default)
POSTURE = ("dataset.retarget.depth_gain=0",)  # the replay commands the posture alone
FORCE_SET = ("env.finger_force_limit=[13,7,7,7,7]",)


def _env(root, side, base="force", extra=()):
    ids = list(SEQUENCES[side])
    cfg = compose_config([f"dataset.root={root}", "dataset.split=null", "robot=inspire", f"robot.hands=[{side}]",
                          f"base={base}", "env.terminate_on_hand=false",
                          "env.terminate_on_object=false", f"dataset.sequences=[{','.join(ids)}]", *extra])
    env = make_env(cfg=cfg, eval_mode=True, per_demo=True)
    assert env.base_env.bank.ids == ids
    return cfg, env, base_only(build_policy(cfg, env)[0])


def _first_lift_frame(bank, w) -> int:
    z = bank.obj_pos[w, : int(bank.length[w]), 0, 2].numpy()
    lift = np.flatnonzero(z - z[0] >= 0.01)
    assert len(lift), f"{bank.ids[w]}: the reference object never rises 1 cm"
    return int(lift[0])


def _freeze(bank, w, t0) -> None:
    """The reference of world ``w`` stands still from frame ``t0`` on (poses held, velocities zero)."""
    bank.packed[w, t0:] = bank.packed[w, t0].clone()
    bank.q_cmd[w, t0:] = bank.q_cmd[w, t0].clone()  # the command reference is not in the packed table
    for name in ("wrist_linvel", "wrist_angvel", "dq", "body_vel", "obj_linvel", "obj_angvel"):
        getattr(bank, name)[w, t0:] = 0.0


def _object_body(env, w) -> int:
    be = env.base_env
    return be._obj_body[be.bank.obj_names[w][0]]


def _rollout(env, policy, steps, each=None):
    """Deterministic rollout of the base; ``each(k, td)`` after the reset (k = -1) and after every step.
    Returns the finger forces [steps, N, 5]."""
    forces = []
    td = env.reset()
    if each is not None:
        each(-1, td)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for k in range(steps):
            td = env.step(policy(td))
            forces.append(td["next", K.F_SIM].reshape(env.base_env.num_envs, 5).clone())
            if each is not None:
                each(k, td)
            td = env.step_mdp(td)
    return torch.stack(forces).numpy()


PIN_DAMPING = 1e4  # N·s/m (N·m·s/rad) on the object's free joint, integrated implicitly by MuJoCo


def _pinned_forces(root, side, base, extra=()):
    """Finger forces over 0.5 s from a reset at each sequence's first lift frame + 0.2 s, the reference
    frozen there and the object pinned (floated against gravity, its free joint damped at PIN_DAMPING:
    10 N moves it 1 mm/s); the force targets (F_human, capped at the ceilings for base=force); the
    object's largest displacement."""
    cfg, env, policy = _env(root, side, base, extra)
    be, bank, m = env.base_env, env.base_env.bank, env.base_env.mj_model
    n = be.num_envs
    t0 = torch.tensor([_first_lift_frame(bank, w) + CONTROL_HZ // 5 for w in range(n)])
    for w in range(n):
        _freeze(bank, w, int(t0[w]))
    f_human = bank.f_human[torch.arange(n), t0, 0].numpy()  # [N, 5]
    target = np.minimum(f_human, [float(cfg.base.thumb_ceiling)] + [float(cfg.base.ceiling)] * 4) if base == "force" else f_human
    be.start_frame = t0
    xfrc = be.backend.xfrc.copy()
    for w in range(n):
        b = _object_body(env, w)
        xfrc[w, b, 2] = m.body_mass[b] * -m.opt.gravity[2]
        m.dof_damping[m.body_dofadr[b]:m.body_dofadr[b] + 6] = PIN_DAMPING
    be.backend.set_xfrc(xfrc)
    start, moved = {}, np.zeros(n)

    def track(k, td):
        for w in range(n):
            p = be.backend.data(w).xpos[_object_body(env, w)].copy()
            start.setdefault(w, p)
            moved[w] = max(moved[w], float(np.linalg.norm(p - start[w])))

    forces = _rollout(env, policy, CONTROL_HZ // 2, track)
    env.close()
    return forces, target, bank.ids, moved


@pytest.mark.parametrize("side", ["right", "left"])
def test_force_base_reaches_the_human_force_on_a_pinned_object_within_0_3_s(lift_root, side):
    """The cube and the can; not the bottle, whose reference thumb at the lift is unopposed (yaw 0.05 of
    1.31 rad, 1.6 mm off the surface): no flexion brings it to the surface from a reset there (in (b),
    from frame 0, the fingers push the bottle into it)."""
    forces, target, ids, moved = _pinned_forces(lift_root, side, "force")
    settle = int(0.3 * CONTROL_HZ)  # steps: 0.3 s
    for w, sid in enumerate(ids):
        if sid == "shake_00056":
            continue
        assert moved[w] < 0.002, f"{sid}: the pinned object moved {1000 * moved[w]:.1f} mm"
        pressing = target[w] > 1.0
        assert pressing.sum() >= 2, f"{sid}: fewer than two fingers press at the lift"
        err = np.abs(forces[settle - 1:, w] - target[w]) / np.maximum(target[w], 1e-9)  # from 0.3 s to 0.5 s
        print(sid, "target N", target[w].round(2), "F_sim at 0.3 s", forces[settle - 1, w].round(2),
              "worst relative error 0.3-0.5 s", err[:, pressing].max(0).round(3))
        assert (err[:, pressing] <= 0.25).all(), f"{sid}: a pressing finger is off its force target by > 25 %"
    replay = _pinned_forces(lift_root, side, "replay", POSTURE)[0]  # the reference posture alone carries no force
    for w, sid in enumerate(ids):
        if sid == "shake_00056":
            continue
        pressing = target[w] > 1.0
        print(sid, "replay F_sim at 0.3 s", replay[settle - 1, w].round(2))
        assert replay[settle - 1, w][pressing].sum() < 0.5 * target[w][pressing].sum()


@pytest.mark.parametrize("side", ["right", "left"])
def test_commanded_depth_presses_and_force_set_caps_every_finger_on_a_pinned_object(lift_root, side):
    """The plain replay of the command reference (``depth_gain`` 0.04 rad/N) presses where the posture
    alone does not (at least half the human's summed force of the pressing fingers); with the real hand's
    FORCE_SET (13 N thumb, 7 N fingers) every finger's mean force from 0.3 s to 0.5 s is within 10 % of its
    limit or below, its peak within 30 %, while without it some finger's mean is 30 % above its limit."""
    limit = np.array([13.0, 7.0, 7.0, 7.0, 7.0])
    free, target, ids, _ = _pinned_forces(lift_root, side, "replay", DEPTH)
    capped = _pinned_forces(lift_root, side, "replay", DEPTH + FORCE_SET)[0]
    settle = int(0.3 * CONTROL_HZ)
    for w, sid in enumerate(ids):
        pressing = target[w] > 1.0
        print(sid, "human N", target[w].round(2), "depth replay", free[settle - 1, w].round(2),
              "with FORCE_SET", capped[settle - 1, w].round(2))
        if sid != "shake_00056":  # the bottle's thumb is unopposed at its lift (see above)
            assert free[settle - 1, w][pressing].sum() >= 0.5 * target[w][pressing].sum(), sid
        late = capped[settle - 1:, w]
        assert (late.mean(0) <= 1.1 * limit).all() and (late.max(0) <= 1.3 * limit).all(), \
            f"{sid}: a finger above its FORCE_SET limit: mean {late.mean(0).round(2)}, peak {late.max(0).round(2)} N"
    assert (free[settle - 1:].mean(0) > 1.3 * limit).any(), "no finger presses above its limit without FORCE_SET"


@pytest.mark.parametrize("base, extra", [("force", ()), ("replay", DEPTH)], ids=["force", "depth"])
@pytest.mark.parametrize("side", ["right", "left"])
def test_the_bases_lift_the_cube_and_twice_the_bottle_and_the_can_10_cm_without_slipping(lift_root, side, base, extra):
    """From frame 0 the base (the force base, or the plain replay of the command reference, the default)
    replays the reference up to its first lift frame; the reference then stands still for 0.5 s and the
    wrist rises 10 cm in 1 s (the fingers held); the objects weigh their dataset mass times SEQUENCES'
    factor. Rise of the object >= 8 cm, its drift in the hand frame < 1 cm."""
    cfg, env, policy = _env(lift_root, side, base, extra)
    be, bank, m = env.base_env, env.base_env.bank, env.base_env.mj_model
    n, T = be.num_envs, bank.packed.shape[1]
    t0 = [_first_lift_frame(bank, w) for w in range(n)]
    hold, rise_steps = CONTROL_HZ // 2, CONTROL_HZ
    for w, sid in enumerate(bank.ids):
        _freeze(bank, w, t0[w])
        ramp = torch.clamp((torch.arange(T) - t0[w] - hold).float() / rise_steps, 0.0, 1.0) * 0.10
        bank.wrist_pos[w, :, 0, 2] += ramp
        bank.obj_pos[w, :, 0, 2] += ramp
        moving = (torch.arange(T) > t0[w] + hold) & (torch.arange(T) <= t0[w] + hold + rise_steps)
        bank.wrist_linvel[w, :, 0, 2] += torch.where(moving, 0.10 * CONTROL_HZ / rise_steps, 0.0)
        b = _object_body(env, w)
        m.body_mass[b] *= SEQUENCES[side][sid]
        m.body_inertia[b] *= SEQUENCES[side][sid]
    palm = m.body(f"{HAND_PREFIX[side]}hand_base_link").id
    start, final = {}, {}

    def record(k, td):
        for w in range(n):
            if k in (t0[w] + hold, t0[w] + hold + rise_steps + hold):
                d = be.backend.data(w)
                b = _object_body(env, w)
                rel = d.xmat[palm].reshape(3, 3).T @ (d.xpos[b] - d.xpos[palm])
                (start if k == t0[w] + hold else final)[w] = (d.xpos[b].copy(), rel)

    _rollout(env, policy, max(t0) + 2 * hold + rise_steps + 1, record)
    env.close()
    for w, sid in enumerate(bank.ids):
        rise = final[w][0][2] - start[w][0][2]
        slip = float(np.linalg.norm(final[w][1] - start[w][1]))
        print(f"{sid}: mass x{SEQUENCES[side][sid]}, rise {100 * rise:.1f} cm, slip in the hand {100 * slip:.2f} cm")
        assert rise >= 0.08 and slip < 0.01, sid


def test_the_simulated_grasps_of_the_force_base_s_lifts_hold_1_2_times_the_weight(lift_root):
    """From frame 0, the force base lifts the cube and the bottle (benchmarks/lifts.py: within 3 cm); over
    the lift frames the simulated contacts can hold 1.2 m g (friction cones, mu = 1, the real hand's
    per-finger limits) in >= 90 % of them, the cube's commanded grasp too."""
    from tactiskill.evaluation.capacity import RolloutGrasps

    cfg, env, policy = _env(lift_root, "right")
    be = env.base_env
    td = env.reset()
    z0 = be.ref("obj_pos")[..., 2].clone()
    grasps = RolloutGrasps(be)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(int(be.bank.length.max()) - 1):
            td = env.step(policy(td))
            grasps.record(z0)
            td = env.step_mdp(td)
    shares = {sid: grasps.shares(w, 0) for w, sid in enumerate(be.bank.ids)}
    env.close()
    print(shares)
    assert shares["pick_place_00000"]["sim"] >= 0.9 and shares["pick_place_00000"]["cmd"] >= 0.9
    assert shares["shake_00056"]["sim"] >= 0.9
    assert len(grasps.rows[(0, 0)]["sim"]) > CONTROL_HZ // 2  # the cube is held up for more than 0.5 s

"""tactiskill.policies: the contact gate, the residual low-pass, the base-only policy and the composite policy
built from the config."""

import numpy as np
import pytest
import torch

from tactiskill import keys as K
from tactiskill.config import compose_config
from tactiskill.envs.factory import make_env
from .conftest import CHEAP, JOINTS, env_cfg, joint_finger


def test_contact_gate_keeps_free_fingers_on_the_base(synth_root):
    from tactiskill.envs.factory import make_env
    from tactiskill.sim.inspire import FINGERS
    from tactiskill.policies.factory import base_only
    from tactiskill.objectives.penalties import BoundsLoss
    from tactiskill.policies.actor import residual_net
    from tactiskill.policies.compose import ComposeAction, ContactGate
    from tactiskill.policies.factory import build_policy

    jf = joint_finger()
    joints = JOINTS
    f = torch.zeros(2, 5)
    d = torch.full((2, 5), 0.05)
    f[0, FINGERS.index("index")] = 2.0  # world 0 presses with the index
    d[1, FINGERS.index("thumb")] = 0.004  # world 1's human thumb is about to touch
    w = ContactGate(jf, 1, wrist=False, tau=0.3, distance=0.01)(f, d)
    assert w[0].tolist() == [1.0 if j.startswith("index") else 0.0 for j in joints]
    assert w[1].tolist() == [1.0 if j.startswith("thumb") else 0.0 for j in joints]
    wrist = ContactGate(jf, 1, wrist=True, tau=0.3, distance=0.01)(f, d)
    assert wrist.shape == (2, 18) and wrist[0, 0].item() == 0.0 and wrist[0, 12:].tolist() == [1.0] * 6
    compose = ComposeAction(1, finger_scale=0.5, wrist_scale=1.0, wrist=False, gated=True)
    base, res = torch.zeros(2, 18), torch.full((2, 12), 0.4)
    out = compose(base, res, w)
    assert torch.equal(out[:, :12], 0.2 * w) and torch.equal(out[:, 12:], base[:, 12:])
    base[:, :12] = 0.9  # the bounds penalty sees the gated command: only the gated-on dims leave the box
    loss, frac = BoundsLoss(compose)(base, res, w)
    assert loss.item() == pytest.approx((2 + 4) * 0.1 ** 2 / 2, rel=1e-4) and frac.item() == pytest.approx(6 / 36)
    with pytest.raises(ValueError, match="gate_distance"):
        ContactGate(jf, 1, wrist=False, tau=0.3, distance=-0.01)

    # through the config: the policy writes the gate it used, free fingers get exactly the base command
    cfg = compose_config([f"dataset.root={synth_root}", "dataset.split=null", "algo.residual.gate=contact", *CHEAP])
    env = make_env(cfg=cfg, num_envs=4, seed=0)
    policy, actor, _ = build_policy(cfg, env)
    last = [m for m in residual_net(actor).modules() if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.fill_(0.5)
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        for _ in range(30):  # until some world's human is in contact
            td = policy(td)
            if (td[K.RESIDUAL_GATE] > 0).any() and (td[K.RESIDUAL_GATE] == 0).any():
                break
            td = env.step(td)["next"]
        gate = td[K.RESIDUAL_GATE]
        assert (gate > 0).any() and (gate == 0).any()
        base_cmd = base_only(policy)(td.clone())[K.ACTION]
    fingers = td[K.ACTION].reshape(4, 1, 18)[..., :12].reshape(4, 12)
    free = gate == 0
    base_f = base_cmd.reshape(4, 1, 18)[..., :12].reshape(4, 12)
    assert torch.equal(fingers[free], base_f[free])
    on = ~free & (base_f < 1.0)  # a pressing finger's command can sit at its joint limit: no room to add
    assert on.any() and (fingers[on] != base_f[on]).all()
    # the likelihood counts only the dims that reach the env: gated-off samples leave PPO's ratio alone
    from tactiskill.policies.actor import ResidualNormal

    dist = actor.get_dist(td)
    assert isinstance(dist, ResidualNormal) and dist.mask is not None
    moved = td[K.RESIDUAL].clone()
    moved[free] += 1.0
    assert torch.allclose(dist.log_prob(moved), dist.log_prob(td[K.RESIDUAL]))
    moved[~free] += 1.0
    touching = (~free).any(-1)  # worlds with some finger in contact
    assert (dist.log_prob(moved)[touching] < dist.log_prob(td[K.RESIDUAL])[touching]).all()
    assert (dist.log_prob(moved)[~touching] == 0).all()
    with pytest.raises(KeyError, match="algo.residual.gate"):
        build_policy(compose_config([f"dataset.root={synth_root}", "algo.residual.gate=always", *CHEAP]), env)


def test_residual_smoothing_low_passes_only_the_residual(synth_root):
    """algo.residual.smoothing = a: the policy sends base + r_t with r_t = a r_{t-1} + (1 - a)(action - base),
    restarting at each reset (the env's is_init); build_policy adds the filter only for a > 0."""
    from tensordict.nn import TensorDictModule

    from tactiskill.policies.compose import ResidualLowPass
    from tactiskill.policies.factory import build_policy

    cfg = env_cfg(synth_root, "inspire", "algo.residual.smoothing=0.5", "env.terminate_on_object=false",
               "env.missed_contact=false")
    e = make_env(cfg=cfg, num_envs=2, eval_mode=True)
    be = e.base_env
    lo, hi = be.q_lower.numpy(), be.q_upper.numpy()
    lowpass = TensorDictModule(ResidualLowPass(0.5), in_keys=[K.ACTION, K.BASE_ACTION, K.IS_INIT], out_keys=[K.ACTION])

    def finger_residual(base):  # the finger command the env sent, back in action units, minus the base
        return (be.backend.ctrl[:, be._finger_act[0]] - lo) / (0.5 * (hi - lo)) - 1.0 - base[:, :12].numpy()

    def applied(td, residual):
        base = be.base_action()
        td[K.BASE_ACTION] = base
        td[K.ACTION] = base + residual
        td = e.step_mdp(e.step(lowpass(td)))
        return td, finger_residual(base)

    r = torch.zeros(2, 18)
    r[:, :12] = 0.2
    td = e.reset()
    assert td[K.IS_INIT].all()
    for want in (0.1, 0.15, 0.175):  # the step response of the filter
        td, got = applied(td, r)
        np.testing.assert_allclose(got, want, atol=1e-5)
        assert not td[K.IS_INIT].any()
    td = e.reset()
    td, got = applied(td, r)
    np.testing.assert_allclose(got, 0.1, atol=1e-5)  # restarted
    kinds = lambda p: [type(getattr(m, "module", m)).__name__ for m in p.module]
    assert "ResidualLowPass" in kinds(build_policy(cfg, e)[0])
    off = env_cfg(synth_root, "inspire", "algo.residual.smoothing=0")
    assert "ResidualLowPass" not in kinds(build_policy(off, make_env(cfg=off, num_envs=2))[0])
    with pytest.raises(ValueError, match="algo.residual.smoothing"):
        build_policy(env_cfg(synth_root, "inspire", "algo.residual.smoothing=1.0"), e)


def _bank_env(f_human):
    """A stand-in env for the bases: one demo, one hand, the reference at mid-range, ``f_human`` [T, 5]."""
    from types import SimpleNamespace

    t = f_human.shape[0]
    jf = joint_finger()
    q = torch.zeros(1, t, 1, 12)
    bank = SimpleNamespace(q=q, q_cmd=q, f_human=f_human.reshape(1, t, 1, 5), length=torch.tensor([t]))
    flex = torch.tensor([0.0 if n == "thumb_yaw" else 1.0 for n in JOINTS])
    return SimpleNamespace(bank=bank, q_lower=torch.full((12,), -1.0), q_upper=torch.full((12,), 1.0), joint_finger=jf,
                           flex_mask=flex, num_hands=1)


def test_force_base_integrates_the_force_error_up_to_the_ceiling_and_releases():
    """base=force: while the human presses with a finger its flexion offset grows with the force error
    (gain x error per step), the target capped at the finger's ceiling; it stops growing where the
    measured force reaches the target, never exceeds max_offset, shrinks at ``release`` when the human
    lets go, and restarts at a reset. The thumb's yaw never moves."""
    from tactiskill.policies.bases import ForceBase

    f_human = torch.zeros(10, 5)
    f_human[:6, 1] = 20.0  # the index presses 20 N (above its 7 N ceiling) for six frames
    f_human[:6, 0] = 5.0  # the thumb 5 N
    base = ForceBase(_bank_env(f_human), gain=0.01, ceiling=7.0, thumb_ceiling=13.0, tau=0.3, max_offset=0.5, release=0.25)
    demo, init, no = torch.zeros(1, dtype=torch.long), torch.ones(1, 1, dtype=torch.bool), torch.zeros(1, 1, dtype=torch.bool)
    f_sim = torch.zeros(1, 5)
    cmd = base(demo, torch.zeros(1, dtype=torch.long), f_sim, init)
    index = [JOINTS.index("index_a"), JOINTS.index("index_b")]
    assert base.offset[0, 0].tolist() == pytest.approx([0.05, 0.07, 0.0, 0.0, 0.0])  # 0.01 x (5, min(20, 7)) N
    assert cmd[0, index].tolist() == pytest.approx([0.07, 0.07]) and cmd[0, JOINTS.index("thumb_yaw")] == 0.0
    f_sim[0, 1] = 7.0  # the index now feels its ceiling: its offset holds
    base(demo, torch.ones(1, dtype=torch.long), f_sim, no)
    assert base.offset[0, 0, 1].item() == pytest.approx(0.07) and base.offset[0, 0, 0].item() == pytest.approx(0.10)
    f_sim[0, 1] = 0.0
    for k in range(2, 5):  # no force: it grows to max_offset and no further
        base(demo, torch.tensor([k]), f_sim, no)
    assert base.offset[0, 0, 1].item() == pytest.approx(0.28)
    for k in range(5, 5 + 30):
        base(demo, torch.tensor([min(k, 4)]), f_sim, no)
    assert base.offset[0, 0, 1].item() == pytest.approx(0.5)
    base(demo, torch.tensor([6]), f_sim, no)  # frame 7: the human let go -> release by 0.25 x 0.5 per step
    assert base.offset[0, 0, 1].item() == pytest.approx(0.375)
    base(demo, torch.tensor([6]), f_sim, init)  # a reset restarts the offset
    assert base.offset.abs().max().item() == 0.0
    with pytest.raises(ValueError, match="base.gain"):
        ForceBase(_bank_env(f_human), gain=0.0, ceiling=7.0, thumb_ceiling=13.0, tau=0.3, max_offset=0.5, release=0.1)
    # min_offset < 0: a finger whose posture alone presses harder than the human opens, down to min_offset
    base = ForceBase(_bank_env(f_human), gain=0.01, ceiling=7.0, thumb_ceiling=13.0, tau=0.3, max_offset=0.5,
                     release=0.02, min_offset=-0.05)
    f_sim = torch.zeros(1, 5)
    f_sim[0, 0] = 8.0  # the thumb feels 8 N against the human's 5 N: -0.03 rad per step, then held at -0.05
    base(demo, torch.zeros(1, dtype=torch.long), f_sim, init)
    assert base.offset[0, 0, 0].item() == pytest.approx(-0.03)
    base(demo, torch.ones(1, dtype=torch.long), f_sim, no)
    assert base.offset[0, 0, 0].item() == pytest.approx(-0.05)
    base(demo, torch.tensor([6]), f_sim, no)  # released: back toward 0 by 0.02 x 0.5 per step
    assert base.offset[0, 0, 0].item() == pytest.approx(-0.04)
    with pytest.raises(ValueError, match="base.min_offset"):
        ForceBase(_bank_env(f_human), gain=0.01, ceiling=7.0, thumb_ceiling=13.0, tau=0.3, max_offset=0.5,
                  release=0.1, min_offset=0.1)


def test_force_base_takes_the_thumb_yaw_from_the_command_reference_and_the_flexion_from_the_posture():
    """A command reference that differs from the posture (the commanded depth on the flexion joints, a
    searched turn of the thumb's yaw): the force base's flexion targets stay the posture's plus its own
    offset, its thumb yaw is the command reference's."""
    from tactiskill.policies.bases import ForceBase

    env = _bank_env(torch.zeros(4, 5))
    env.bank.q_cmd = env.bank.q + 0.2  # every joint 0.2 rad past the posture
    base = ForceBase(env, gain=0.01, ceiling=7.0, thumb_ceiling=13.0, tau=0.3, max_offset=0.5, release=0.25)
    cmd = base(torch.zeros(1, dtype=torch.long), torch.zeros(1, dtype=torch.long), torch.zeros(1, 5),
               torch.ones(1, 1, dtype=torch.bool))
    yaw = JOINTS.index("thumb_yaw")
    assert cmd[0, yaw].item() == pytest.approx(0.2)
    assert torch.all(cmd[0, [j for j in range(12) if j != yaw]] == 0.0)  # no force asked: the posture


def _tactile_rollout(cfg, mutate, steps=40):
    """Observations, critic observations, actions and rewards of a seeded deterministic rollout after
    ``mutate(bank)`` edits the demos' tactile data in place."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from tactiskill.envs.factory import make_env
    from tactiskill.policies.actor import residual_net
    from tactiskill.policies.factory import build_policy

    env = make_env(cfg=cfg, num_envs=4, seed=0)
    mutate(env.base_env.bank)
    torch.manual_seed(0)
    policy, actor, _ = build_policy(cfg, env)
    last = [m for m in residual_net(actor).modules() if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad():
        last.weight.normal_(0.0, 0.3)  # a residual that reacts to every input, tactile slot included
    out = []
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        for _ in range(steps):
            td = env.step(policy(td))
            out.append(torch.cat([td[K.OBSERVATION], td[K.CRITIC_OBSERVATION], td[K.ACTION],
                                  td["next", K.REWARD]], -1))
            td = env.step_mdp(td)
    env.close()
    return torch.stack(out)


def _zero_tactile(bank):
    bank.f_human.zero_()
    bank.contact.zero_()


def _swap_tactile(bank):
    bank.f_human.copy_(bank.f_human.roll(1, dims=0))  # every demo gets another demo's forces
    bank.contact.copy_(bank.contact.roll(1, dims=0))


@pytest.mark.parametrize("reward", ["kinematic", "full"])
def test_the_kinematic_baseline_reads_no_tactile_signal(synth_root, reward):
    """reward=kinematic is the paper's kinematic baseline: with every demo's tactile data zeroed or taken
    from another demo, its observations (actor and critic), actions and rewards stay bit-identical;
    Full's change. Re-opening a tactile path under it is refused with the option named."""
    cfg = compose_config([f"dataset.root={synth_root}", "dataset.split=null", f"reward={reward}", *CHEAP])
    ref = _tactile_rollout(cfg, lambda bank: None)
    for mutate in (_zero_tactile, _swap_tactile):
        other = _tactile_rollout(cfg, mutate)
        if reward == "kinematic":
            assert torch.equal(other, ref), mutate.__name__
        else:
            assert not torch.equal(other, ref), mutate.__name__
    if reward == "kinematic":
        from tactiskill.envs.factory import make_env
        from tactiskill.policies.factory import build_policy

        for extra, name in ((["obs=default"], "obs.actor has tactile_target"),
                            (["algo.residual.gate=contact"], "algo.residual.gate=contact"),
                            (["algo.residual_l2_gate=free"], "residual_l2_gate=free"), (["base=force"], "base=force"),
                            (["+reward.terms.over={kernel:safety_penalty,weight:0.1,delta:1.0,f_max:40.0}"],
                             "reward.terms.over reads F_human")):
            bad = compose_config([f"dataset.root={synth_root}", "dataset.split=null", "reward=kinematic", *CHEAP, *extra])
            with pytest.raises(ValueError, match=name):
                build_policy(bad, make_env(cfg=bad, num_envs=2, seed=0))

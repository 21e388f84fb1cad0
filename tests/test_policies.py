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
    assert torch.equal(fingers[free], base_cmd.reshape(4, 1, 18)[..., :12].reshape(4, 12)[free])
    assert (fingers[~free] != base_cmd.reshape(4, 1, 18)[..., :12].reshape(4, 12)[~free]).all()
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

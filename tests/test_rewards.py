"""Reward kernels on hand-computed cases (no simulator)."""

import math

import pytest
import torch
from tensordict import TensorDict

from tactiskill.rewards import kernels, tactile
from tactiskill.rewards.composer import RewardComposer


def test_guidance_counts_shared_contacts():
    f_sim = torch.tensor([[0.5, 0.0, 2.0, 0.31, 0.0]])
    f_hum = torch.tensor([[1.0, 1.0, 0.2, 0.4, 0.0]])
    # fingers 0 and 3 are in contact in both; finger 1 only human, finger 2 only sim
    assert tactile.guidance(f_sim, f_hum, 0.3).item() == pytest.approx(2 / 5)


def test_alignment_is_one_when_equal_and_tanh_otherwise():
    f = torch.tensor([[1.0, 2.0, 3.0, 0.0, 0.0]])
    assert tactile.alignment(f, f, 2.0).item() == pytest.approx(1.0)
    g = f + torch.tensor([[2.0, 0.0, 0.0, 0.0, 0.0]])
    assert tactile.alignment(g, f, 2.0).item() == pytest.approx((4 + 1 - math.tanh(1.0)) / 5)


def test_safety_penalises_only_excess_over_the_dynamic_limit():
    f_h = torch.tensor([[1.0, 1.0, 39.5, 0.0, 0.0]])
    below = torch.tensor([[1.9, 0.0, 40.0, 0.9, 0.0]])
    assert tactile.safety(below, f_h, delta=1.0, lam=0.5, f_max=40.0).item() == pytest.approx(1.0)
    over = torch.tensor([[4.0, 0.0, 41.0, 0.0, 0.0]])  # excess 2 N on finger 0, 1 N over f_max on finger 2
    assert tactile.safety(over, f_h, 1.0, 0.5, 40.0).item() == pytest.approx(math.exp(-0.5 * (4 + 1)))


def test_safety_penalty_is_minus_the_squared_excess_in_newtons():
    ctx = _ctx(n=1, h=2)
    ctx["f_human"][0, 0] = torch.tensor([1.0, 1.0, 39.5, 0.0, 0.0])
    ctx["f_sim"][0, 0] = torch.tensor([4.0, 0.0, 41.0, 1.0, 0.0])  # 2 N over on finger 0, 1 N on 2 (f_max)
    ctx["f_sim"][0, 1] = torch.tensor([0.0, 0.0, 0.0, 1.5, 0.0])  # left hand: 0.5 N over the 1 N margin
    pen = kernels.safety_penalty(ctx, delta=1.0, f_max=40.0)
    assert pen.item() == pytest.approx(-(4.0 + 1.0 + 0.25))
    assert kernels.safety(ctx, delta=1.0, lam=0.5, f_max=40.0).item() == pytest.approx(
        math.exp(-0.5 * 5.0) + math.exp(-0.5 * 0.25))
    ctx["f_sim"].zero_()
    assert kernels.safety_penalty(ctx, delta=1.0, f_max=40.0).item() == 0.0


def test_tactile_functions_keep_leading_dims():
    x = torch.rand(3, 2, 5)
    assert tactile.alignment(x, x, 1.0).shape == (3, 2)


def _ctx(n=2, h=1):
    z = lambda *s: torch.zeros(n, h, *s)
    q = torch.zeros(n, h, 4)
    q[..., 0] = 1
    return TensorDict({
        "tip_pos": z(5, 3), "ref_tip_pos": z(5, 3), "body_pos": z(17, 3), "ref_body_pos": z(17, 3),
        "body_vel": z(17, 3), "ref_body_vel": z(17, 3),
        "wrist_pos": z(3), "ref_wrist_pos": z(3), "wrist_quat": q.clone(), "ref_wrist_quat": q.clone(),
        "wrist_linvel": z(3), "ref_wrist_linvel": z(3), "wrist_angvel": z(3), "ref_wrist_angvel": z(3),
        "joint_vel": z(12), "joint_torque": z(12), "wrist_wrench": z(6), "obj_pos": z(3), "ref_obj_pos": z(3),
        "obj_quat": q.clone(), "ref_obj_quat": q.clone(), "obj_linvel": z(3), "ref_obj_linvel": z(3),
        "obj_angvel": z(3), "ref_obj_angvel": z(3), "f_sim": z(5), "f_human": z(5), "tip_force": z(5, 3),
        "ref_tip_distance": z(5) + 1.0}, batch_size=[n])


def test_kinematic_kernels_on_hand_computed_cases():
    ctx = _ctx()
    assert kernels.wrist_pos(ctx, k=40.0).tolist() == [1.0, 1.0]
    ctx["wrist_pos"][0, 0, 0] = 0.01
    assert kernels.wrist_pos(ctx, k=40.0)[0].item() == pytest.approx(math.exp(-0.4))
    ctx["tip_pos"][1, 0, 0, 2] = 0.02  # thumb tip 2 cm off in world 1
    assert kernels.fingertip(ctx, k=100.0, finger="thumb")[1].item() == pytest.approx(math.exp(-2.0))
    assert kernels.fingertip(ctx, k=100.0, finger="index")[1].item() == pytest.approx(1.0)
    half = torch.tensor([math.cos(0.25), math.sin(0.25), 0.0, 0.0])  # a 0.5 rad rotation about x
    ctx["obj_quat"][0, 0] = half
    assert kernels.object_rot(ctx, k=3.0)[0].item() == pytest.approx(math.exp(-1.5), rel=1e-5)
    ctx["joint_torque"][0, 0, 0], ctx["joint_vel"][0, 0, 0] = 0.5, -2.0
    assert kernels.finger_power(ctx, k=10.0)[0].item() == pytest.approx(math.exp(-10.0))


def test_level_and_joint_velocity_kernels_on_hand_computed_cases():
    from tactiskill.retarget.kinematics import HAND_BODIES, LEVEL1, LEVEL2, TIPS
    # the kinematic baseline's split of the 17 non-wrist bodies: 3 level-1, 9 level-2, 5 tips
    assert LEVEL1 == ("index_proximal", "middle_proximal", "thumb_proximal")
    assert len(HAND_BODIES) == 17 and len(LEVEL2) == 9 and len(TIPS) == 5
    assert set(LEVEL1) | set(LEVEL2) | set(TIPS) == set(HAND_BODIES)
    ctx = _ctx()
    thumb_prox, thumb_inter = HAND_BODIES.index("thumb_proximal"), HAND_BODIES.index("thumb_intermediate")
    ctx["body_pos"][0, 0, thumb_prox, 1] = 0.03  # 3 cm off: level-1 mean error 1 cm
    assert kernels.joints_level1(ctx, k=50.0)[0].item() == pytest.approx(math.exp(-0.5))
    assert kernels.joints_level2(ctx, k=40.0)[0].item() == pytest.approx(1.0)
    ctx["body_pos"][1, 0, thumb_inter, 0] = 0.09  # level 2: 9 cm / 9 bodies = 1 cm
    assert kernels.joints_level2(ctx, k=40.0)[1].item() == pytest.approx(math.exp(-0.4))
    assert kernels.joints_level1(ctx, k=50.0)[1].item() == pytest.approx(1.0)
    # joint velocities: MAE over 17 bodies x 3 axes; 5.1 m/s on one axis of one body -> 0.1 m/s
    ctx["body_vel"][0, 0, 4, 2] = 5.1
    ctx["ref_body_vel"][1, 0, :, :] = 0.2  # every body and axis 0.2 m/s off
    v = kernels.joints_vel(ctx, k=1.0)
    assert v[0].item() == pytest.approx(math.exp(-0.1)) and v[1].item() == pytest.approx(math.exp(-0.2))


def test_contact_kernel_rewards_force_only_near_the_reference_object():
    ctx = _ctx()
    ctx["tip_force"][:, 0, 1] = torch.tensor([0.0, 0.0, 2.0])
    assert kernels.contact(ctx)[0].item() == pytest.approx(math.exp(-1 / 1e-5), abs=1e-12)  # human far: w = 0
    ctx["ref_tip_distance"][:, 0, 1] = 0.01  # human index within 2 cm: w = 1
    assert kernels.contact(ctx)[0].item() == pytest.approx(math.exp(-1 / (2.0 + 1e-5)))


def test_bimanual_kernels_sum_the_hands():
    ctx = _ctx(h=2)
    assert kernels.object_pos(ctx, k=80.0).tolist() == [2.0, 2.0]


def test_composer_applies_weights_and_skips_null_and_zero_terms():
    comp = RewardComposer({"a": {"kernel": "wrist_pos", "weight": 2.0, "k": 40.0}, "b": None,
                           "c": {"kernel": "object_pos", "weight": 0.0, "k": 80.0},
                           "g": {"kernel": "guidance", "weight": 0.6, "tau": 0.3}})
    assert comp.active_terms == ["a", "g"]
    total, terms = comp(_ctx())
    assert terms["a"].tolist() == [2.0, 2.0] and terms["g"].tolist() == [0.0, 0.0]
    assert total.tolist() == [2.0, 2.0]
    with pytest.raises(KeyError, match="unknown kernel 'nope'"):
        RewardComposer({"x": {"kernel": "nope", "weight": 1.0}})
    with pytest.raises(KeyError, match="missing 'weight'"):
        RewardComposer({"x": {"kernel": "wrist_pos", "k": 1.0}})


def test_composer_names_a_non_finite_term():
    comp = RewardComposer({"a": {"kernel": "wrist_pos", "weight": 1.0, "k": 40.0},
                           "v": {"kernel": "wrist_linvel", "weight": 0.1, "k": 1.0}})
    ctx = _ctx()
    ctx["wrist_linvel"][1, 0, 0] = float("nan")
    with pytest.raises(FloatingPointError, match=r"\['v'\]"):
        comp(ctx)


def test_a_deferred_composer_names_the_non_finite_term_at_its_check():
    """The device path (``deferred``) keeps the finiteness flags on the device at each call and raises,
    naming the term, when ``check()`` reads them; a clean check resets them."""
    comp = RewardComposer({"a": {"kernel": "wrist_pos", "weight": 1.0, "k": 40.0},
                           "v": {"kernel": "wrist_linvel", "weight": 0.1, "k": 1.0}})
    comp.deferred = True
    comp(_ctx())
    comp.check()
    ctx = _ctx()
    ctx["wrist_linvel"][1, 0, 0] = float("nan")
    comp(ctx)  # no raise yet
    comp(_ctx())
    with pytest.raises(FloatingPointError, match=r"\['v'\]"):
        comp.check()
    comp.check()  # the flags restarted


def test_reward_context_memoises_shared_errors_and_plain_mappings_do_not():
    ctx = _ctx()
    ctx["tip_pos"][0, 0, 1, 0] = 0.03
    memo = kernels.RewardContext(ctx.items())
    first = kernels.error(memo, "tip_pos")
    assert first[0, 0, 1].item() == pytest.approx(0.03)
    memo["tip_pos"] = torch.zeros_like(ctx["tip_pos"])  # a context is one step's: the cached error stays
    assert kernels.error(memo, "tip_pos") is first
    ctx["tip_pos"][0, 0, 1, 0] = 0.05  # a plain TensorDict is recomputed every call
    assert kernels.error(ctx, "tip_pos")[0, 0, 1].item() == pytest.approx(0.05)
    assert kernels.fingertip(memo, k=100.0, finger="index")[0].item() == pytest.approx(math.exp(-3.0))


def test_batched_exponential_terms_equal_the_kernels_called_one_by_one():
    from omegaconf import OmegaConf

    from tactiskill.config import compose_config

    terms = OmegaConf.to_container(compose_config(["reward=full"]).reward.terms, resolve=True)
    comp = RewardComposer(terms)
    g = torch.Generator().manual_seed(1)
    ctx = _ctx(n=3, h=2)
    for key in list(ctx.keys()):
        if not key.endswith("quat"):
            ctx[key] = ctx[key] + 0.05 * torch.randn(ctx[key].shape, generator=g)
    ctx["f_sim"], ctx["f_human"] = 3 * torch.rand(3, 2, 5, generator=g), 3 * torch.rand(3, 2, 5, generator=g)
    total, out = comp(ctx)
    assert list(out) == list(comp.terms)
    expect = {}
    for name, (fn, w, kw) in comp.terms.items():
        expect[name] = w * fn(ctx, **kw)
        torch.testing.assert_close(out[name], expect[name], rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(total, sum(expect.values()), rtol=1e-5, atol=1e-5)
    assert len(comp._exp) == 18 and total.min() > 0
    with pytest.raises(KeyError, match="needs 'k'"):
        RewardComposer({"p": {"kernel": "object_pos", "weight": 1.0}})

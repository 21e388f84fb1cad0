"""tactiskill.objectives: the bounds loss and residual prior on the policy mean, the PPO update's minibatch
keys, the value normalisation and the KL-adaptive learning-rate schedule."""

import pytest
import torch
from omegaconf import OmegaConf

from tactiskill import keys as K
from tactiskill.config import compose_config
from .conftest import CHEAP, joint_finger

def test_bounds_loss_pulls_a_mean_outside_the_action_box_back():
    from tensordict import TensorDict

    from tactiskill.objectives.penalties import BoundsLoss
    from tactiskill.policies.actor import make_actor
    from tactiskill.policies.compose import ComposeAction

    actor = make_actor(7, 1, [16], wrist=False, log_std_init=-1.6, init_gain=0.01)
    compose = ComposeAction(1, finger_scale=0.5, wrist_scale=1.0, wrist=False)
    bounds = BoundsLoss(compose, coef=1.0)
    mean = lambda td: actor.get_dist(td.select(K.OBSERVATION, K.BASE_ACTION).clone(False)).mean
    last = [m for m in actor.modules() if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.fill_(0.4)  # mean residual 0.4 -> composed finger command base + 0.2
    base = torch.zeros(4, 18)
    base[:, :12] = 0.9  # fingers near the upper limit: 0.9 + 0.2 leaves the box by 0.1 on every finger dim
    td = TensorDict({K.OBSERVATION: torch.randn(4, 7), K.BASE_ACTION: base}, [4])
    loss, frac = bounds(base, mean(td))
    assert loss.item() == pytest.approx(12 * 0.1 ** 2, rel=1e-4)
    assert frac.item() == pytest.approx(12 / 18)
    loss.backward()
    assert (last.bias.grad > 0).all()  # descent lowers the mean back toward the box
    base[:, :12] = 0.5  # inside the box: no penalty, no gradient
    inside, frac = bounds(base, mean(TensorDict({K.OBSERVATION: torch.randn(4, 7), K.BASE_ACTION: base}, [4])))
    assert inside.item() == 0.0 and frac.item() == 0.0
    assert torch.equal(compose(base, torch.full((4, 12), 10.0)).clamp(-1, 1), compose(base, torch.full((4, 12), 10.0)))
    # inside the PPO update the penalty reuses the loss's own forward pass: same value, same gradient
    from tactiskill.policies.networks import make_critic
    from tactiskill.objectives.ppo import make_loss

    algo = OmegaConf.create({"clip_epsilon": 0.2, "entropy_coef": 0.0, "critic_coef": 1.0, "clip_value": False,
                             "gamma": 0.99, "lmbda": 0.95})
    ppo, _ = make_loss(actor, make_critic(3, [8]), algo)
    base[:, :12] = 0.9
    td = TensorDict({K.OBSERVATION: torch.randn(4, 7), K.BASE_ACTION: base, K.CRITIC_OBSERVATION: torch.randn(4, 3),
                     K.RESIDUAL: torch.randn(4, 12), f"{K.RESIDUAL}_log_prob": torch.zeros(4),
                     "advantage": torch.randn(4, 1), "value_target": torch.randn(4, 1), K.STATE_VALUE: torch.randn(4, 1)}, [4])
    ppo(td)
    reused, _ = bounds(base, ppo.last_dist.mean)
    assert reused.item() == pytest.approx(bounds(base, mean(td))[0].item(), rel=1e-6) and reused.requires_grad
    with pytest.raises(ValueError, match="algo.bounds_loss_coef"):
        BoundsLoss(compose, coef=-1.0)


def test_value_normalisation_keeps_predictions_and_tracks_the_targets():
    from tactiskill.policies.networks import CriticNet

    critic = CriticNet(5, [16], value_decay=0.5)
    x = torch.randn(32, 5)
    before = critic(x)
    targets = 40.0 + 5.0 * torch.randn(256)
    critic.update_value_stats(targets)  # first batch: the statistics become the batch's
    assert critic.value_mean.item() == pytest.approx(targets.mean().item(), rel=1e-5)
    assert critic.value_std.item() == pytest.approx(targets.std(unbiased=False).item(), rel=1e-3)
    assert torch.allclose(critic(x), before, atol=1e-4)  # PopArt: the update does not move any prediction
    critic.update_value_stats(torch.full((256,), 80.0))  # later batches move them by the decay
    assert critic.value_mean.item() == pytest.approx(0.5 * targets.mean().item() + 40.0, rel=1e-4)
    assert torch.allclose(critic(x), before, atol=1e-3)
    with pytest.raises(FloatingPointError, match="value target"):
        critic.update_value_stats(torch.tensor([1.0, float("nan")]))


def test_kl_schedule_moves_the_actor_lr_only():
    from tactiskill.policies.actor import make_actor
    from tactiskill.policies.networks import make_critic
    from tactiskill.objectives.ppo import LRSchedule, make_loss, make_optimizer

    algo = OmegaConf.create({"clip_epsilon": 0.2, "entropy_coef": 0.0, "critic_coef": 1.0, "clip_value": True,
                             "gamma": 0.99, "lmbda": 0.95, "lr": 3e-4, "critic_lr": 1e-3})
    loss, _ = make_loss(make_actor(7, 1, [16], False, -1.6, 0.01), make_critic(9, [16]), algo)
    optim = make_optimizer(loss, algo)
    sched = LRSchedule(optim, "adaptive", 3e-4, kl_target=0.01)
    sched.step(kl=1.0, progress=0.1)  # KL far above target: the actor's lr drops
    assert optim.param_groups[0]["lr"] == pytest.approx(2e-4) and optim.param_groups[1]["lr"] == pytest.approx(1e-3)
    n_actor = sum(p.numel() for p in optim.param_groups[0]["params"])
    assert n_actor == sum(p.numel() for p in loss.actor_network_params.flatten_keys().values(True, True))
    # a resumed run: the optimiser and the schedule built anew, then loaded in train.py's order; the
    # optimiser's load_state_dict replaces its group dicts, and the schedule must still reach them
    saved_optim, saved_sched = optim.state_dict(), sched.state_dict()
    optim = make_optimizer(loss, algo)
    sched = LRSchedule(optim, "adaptive", 3e-4, kl_target=0.01)
    optim.load_state_dict(saved_optim)
    sched.load_state_dict(saved_sched)
    assert optim.param_groups[0]["lr"] == pytest.approx(2e-4)
    sched.step(kl=1.0, progress=0.2)
    assert optim.param_groups[0]["lr"] == pytest.approx(2e-4 / 1.5) and optim.param_groups[1]["lr"] == pytest.approx(1e-3)
    algo.critic_lr = None  # null: one schedule for both
    optim = make_optimizer(loss, algo)
    LRSchedule(optim, "adaptive", 3e-4, kl_target=0.01).step(kl=1.0, progress=0.1)
    assert [g["lr"] for g in optim.param_groups] == pytest.approx([2e-4, 2e-4])


def test_analytic_kl_is_the_exact_gaussian_kl_and_selectable():
    from torchrl.modules import IndependentNormal

    from tactiskill.objectives.ppo import gaussian_kl, kl_key
    from tactiskill.policies.actor import ResidualNormal

    torch.manual_seed(0)
    mu0, s0, mu1, s1 = torch.randn(64, 12), torch.rand(64, 12) + 0.1, torch.randn(64, 12), torch.rand(64, 12) + 0.1
    new = IndependentNormal(mu1, s1)  # the ungated actor's distribution
    by_hand = (torch.log(s0 / s1) + (s1 ** 2 + (mu1 - mu0) ** 2) / (2 * s0 ** 2) - 0.5).sum(-1).mean()
    assert torch.allclose(gaussian_kl(new, mu0, s0), by_hand)
    assert gaussian_kl(IndependentNormal(mu0, s0), mu0, s0).item() == 0.0
    gate = torch.zeros(64, 12)
    gate[:, :3] = 1.0  # a gated distribution counts only the gate's dims
    part = (torch.log(s0 / s1) + (s1 ** 2 + (mu1 - mu0) ** 2) / (2 * s0 ** 2) - 0.5)[:, :3].sum(-1).mean()
    assert torch.allclose(gaussian_kl(ResidualNormal(mu1, s1, gate=gate), mu0, s0), part)
    assert kl_key(OmegaConf.create({"kl_estimator": "sample"})) == "kl_approx"
    assert kl_key(OmegaConf.create({"kl_estimator": "analytic"})) == "kl"
    with pytest.raises(KeyError, match="algo.kl_estimator"):
        kl_key(OmegaConf.create({"kl_estimator": "exact"}))


def test_free_gated_residual_prior_spares_the_pressing_fingers():
    from tensordict import TensorDict

    from tactiskill.sim.inspire import FINGERS
    from tactiskill.objectives.penalties import ResidualPrior

    jf = joint_finger()
    f_human = torch.zeros(2, 10)
    f_human[0, FINGERS.index("index")] = 2.0  # hand 0 of world 0 presses with the index
    td = TensorDict({K.TACTILE_TARGET: f_human}, [2])
    mu = torch.ones(2, 24)
    free = ResidualPrior(jf, 2, wrist=False, gate="free", tau=0.3, coef=1.0)
    assert free(td, mu).item() == pytest.approx((22 + 24) / 2)  # the two index joints of world 0 are exempt
    assert ResidualPrior(jf, 2, wrist=False, gate="all", tau=0.3, coef=1.0).forward(td, mu).item() == \
        pytest.approx(24.0)
    wrist = ResidualPrior(jf, 2, wrist=True, gate="free", tau=0.3, coef=1.0)
    assert wrist(td, torch.ones(2, 36)).item() == pytest.approx((34 + 36) / 2)  # wrist dims always weighed
    with pytest.raises(KeyError, match="residual_l2_gate"):
        ResidualPrior(jf, 1, wrist=False, gate="contact", tau=0.3, coef=1.0)


@pytest.mark.parametrize("extra", [["algo.residual.gate=none"], ["algo.residual.gate=contact"]])
def test_minibatches_carry_every_key_the_loss_and_penalties_read(synth_root, extra):
    """The update minibatches only ``minibatch_keys`` of the batch; the loss, the KL and both penalties
    computed on that selection equal those on the full batch (a missing key would raise, a wrong one
    change the numbers)."""
    from tactiskill.envs.factory import make_env
    from tactiskill.objectives.ppo import minibatch_keys, minibatch_loss
    from tactiskill.objectives.learner import make_learner
    from tactiskill.policies.factory import build_policy
    from tactiskill.collect import make_collector

    torch.manual_seed(0)
    cfg = compose_config([f"dataset.root={synth_root}", "dataset.split=null", "env.num_envs=4",
                          "algo.horizon=16", *extra, *CHEAP])
    env = make_env(cfg=cfg, seed=0)
    policy, actor, compose = build_policy(cfg, env)
    learner = make_learner(cfg, env, actor, compose)
    col = make_collector(cfg, env, policy, 64)
    batch = next(iter(col)).clone()
    col.shutdown()
    with torch.no_grad():
        learner.gae(batch)
    keys = minibatch_keys(learner.loss, batch)
    assert len(keys) < len(list(batch.keys(True, True))) and ("next", K.OBSERVATION) not in keys
    if extra == ["algo.residual.gate=contact"]:
        assert K.RESIDUAL_GATE in keys
    outs = [minibatch_loss(td.reshape(-1)[:32], learner.loss, learner.bounds, learner.prior)[1]
            for td in (batch, batch.select(*keys))]
    for k in ("loss_objective", "loss_critic", "kl_approx", "kl", "loss_bounds", "loss_residual_l2"):
        assert torch.equal(outs[0][k], outs[1][k]), k
    env.close()

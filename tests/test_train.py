"""Training end to end as a user runs it (tiny budgets, subprocesses): single and bimanual, every
reward term logged, kill -9 and resume, the exported policy."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf

from tactiskill import checkpoint as C
from tactiskill import keys as K
from tactiskill.envs.factory import compose_config
from tactiskill.objectives.policy import actor_from_export
from tactiskill.rewards.composer import RewardComposer
from .conftest import CHEAP

ROOT = Path(__file__).resolve().parents[1]
TINY = ["experiment=smoke", "env.num_envs=8", "algo.frames_per_batch=128", "algo.minibatch=64", "algo.epochs=2",
        "dataset.split=train", "dataset.max_sequences=2", "experiment.eval_splits=[eval]", *CHEAP]


def _run(args, timeout=600, **kw):
    return subprocess.run([sys.executable, "-m", "tactiskill", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, "WANDB_SILENT": "true"}, **kw)


def metrics_rows(run: Path) -> list[dict]:
    with (run / "eval" / "episodes.csv").open() as f:
        return [{**r, "steps": int(r["steps"])} for r in csv.DictReader(f)]


def _csv(run: Path, name: str) -> list[tuple[int, float]]:
    path = run / "logs" / "csv" / "scalars" / f"{name}.csv"
    return [(int(a), float(b)) for a, b in (line.split(",") for line in path.read_text().split())]


@pytest.mark.parametrize("robot", ["inspire", "inspire_bimanual"])
def test_main_trains_evaluates_and_logs_every_term(tmp_path, synth_root, robot):
    run = tmp_path / "run"
    proc = _run([f"robot={robot}", f"dataset.root={synth_root}", "logger=csv", "experiment.total_frames=256",
                 *TINY, f"hydra.run.dir={run}"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    cfg = compose_config([f"robot={robot}"])
    terms = RewardComposer(OmegaConf.to_container(cfg.reward.terms, resolve=True)).active_terms
    for t in terms:  # one reward/<name> curve per enabled term, with a finite value per iteration
        rows = _csv(run, f"reward/{t}")
        assert len(rows) == 2 and all(abs(v) < 1e6 for _, v in rows), t
    assert [s for s, _ in _csv(run, "reward/total")] == [128, 256]
    metrics = json.loads((run / "eval" / "metrics.json").read_text())
    for method in ("policy", "base"):
        m = metrics[method]["eval"]
        assert 0.0 <= m["success_kin"] <= 1.0 and m["ote_t"] >= 0.0 and 0.0 <= m["contact_f1"] <= 1.0
        matched = metrics["matched"]["eval"][method]  # the same metrics over the frames both executed
        assert set(matched) == {"ote_t", "ote_r", "mpjpe", "tip_err", "mtfe", "contact_f1"} and matched["ote_t"] >= 0.0
    rows = metrics_rows(run)
    mean_steps = [sum(r["steps"] for r in rows if r["method"] == m) / sum(r["method"] == m for r in rows)
                  for m in ("policy", "base")]
    assert 1 <= metrics["matched"]["eval"]["frames"] <= min(mean_steps)  # a mean of per-sequence minima
    assert (run / "eval" / "episodes.csv").read_text().count("\n") >= 3  # header + policy + base rows
    assert list((run / "eval" / "plots").glob("forces_eval_*.png"))
    ckpt = C.load(run / C.CHECKPOINT)
    assert ckpt["frames"] == 256 and ckpt["iteration"] == 2


def test_export_has_no_critic_and_runs_on_actor_keys_only(tmp_path, synth_root):
    run = tmp_path / "run"
    proc = _run([f"dataset.root={synth_root}", "logger=csv", "experiment.total_frames=128", *TINY, f"hydra.run.dir={run}"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    export = C.load_export(run)
    assert "critic" not in export and not any(k in K.PRIVILEGED_KEYS for k in export["obs"]["actor"])
    actor = actor_from_export(export)
    from tensordict import TensorDict

    td = TensorDict({K.OBSERVATION: torch.zeros(3, export["obs_dim"]), K.BASE_ACTION: torch.zeros(3, 18)}, [3])
    out = actor(td)  # no critic_observation / privileged key needed
    assert out[K.RESIDUAL].shape == (3, 12)
    with pytest.raises(ValueError, match="not a readable tactiskill file"):
        bad = tmp_path / "bad.pt"
        bad.write_bytes(b"garbage")
        C.load_export(bad)


def test_sigkill_then_resume_continues_the_same_run(tmp_path, synth_root):
    run = tmp_path / "run"
    args = [f"dataset.root={synth_root}", "logger=wandb", "experiment.total_frames=5120", *TINY, "experiment.video=true",
            "experiment.checkpoint_every=1", f"hydra.run.dir={run}"]
    err = open(tmp_path / "stderr.log", "w")  # a file, not a pipe: a full pipe would block the run
    proc = subprocess.Popen([sys.executable, "-m", "tactiskill", *args], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=err, env={**os.environ, "WANDB_SILENT": "true"})
    ckpt_path = run / C.CHECKPOINT
    deadline = time.time() + 500
    it = 0
    while time.time() < deadline and proc.poll() is None:
        if ckpt_path.is_file():
            it = C.load(ckpt_path)["iteration"]
            if it >= 3:
                break
        time.sleep(0.2)
    assert proc.poll() is None, f"run ended before it could be killed: {(tmp_path / 'stderr.log').read_text()[-2000:]}"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed = C.load(ckpt_path)  # the checkpoint survived the kill intact
    logged = max(s for s, _ in _csv(run, "reward/total"))
    assert logged - killed["frames"] <= 128  # lost at most one checkpoint interval (one iteration)
    res = _run([f"resume={run}"], timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    # Hydra logged the resume into the run itself, keeping the run's own .hydra/ record
    assert "logger=wandb" in (run / ".hydra" / "overrides.yaml").read_text()
    assert f"resume={run}" in (run / ".hydra_resume" / "overrides.yaml").read_text()
    final = C.load(ckpt_path)
    assert final["frames"] == 5120 and final["run_id"] == killed["run_id"]
    steps = [s for s, _ in _csv(run, "reward/total")]
    assert steps[-1] == 5120 and min(steps) == 128  # one log, both processes
    resumed = [s for s in steps if s > killed["frames"]]
    assert resumed[0] == killed["frames"] + 128
    offline = list((run / "logs" / "wandb").glob(f"offline-run-*-{killed['run_id']}"))
    assert len(offline) >= 1  # W&B continued the same run id
    assert list((run / "eval").glob("video_eval_*.mp4"))  # rendered headless, and logged to W&B without error
    assert list(run.glob("logs/wandb/offline-run-*/files/media/videos/eval/*.mp4"))


def test_stage1_imitator_then_residual_over_it(tmp_path, synth_root):
    stage1 = tmp_path / "stage1"
    proc = _run([f"dataset.root={synth_root}", "logger=csv", "algo=imitator", "experiment.total_frames=128", *TINY,
                 f"hydra.run.dir={stage1}"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    export = C.load_export(stage1)
    assert export["stage"] == "imitator" and export["residual"]["wrist"] is True
    assert not (stage1 / "logs" / "csv" / "scalars" / "reward" / "object_pos.csv").exists()  # hand-only reward
    stage2 = tmp_path / "stage2"
    proc = _run([f"dataset.root={synth_root}", "logger=csv", "base=imitator", f"base.checkpoint={stage1}",
                 "experiment.total_frames=128", *TINY, f"hydra.run.dir={stage2}"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert C.load_export(stage2)["base"] == "imitator"
    proc = _run([f"dataset.root={synth_root}", "logger=csv", "base=imitator", "experiment.total_frames=128", *TINY,
                 f"hydra.run.dir={tmp_path / 'nockpt'}"])
    assert proc.returncode != 0 and "base.checkpoint" in proc.stderr


def test_multiprocess_collection(tmp_path, synth_root):
    run = tmp_path / "run"
    proc = _run([f"dataset.root={synth_root}", "logger=csv", "algo.collector.workers=2", "env.num_envs=8",
                 "experiment.total_frames=256", *TINY, f"hydra.run.dir={run}"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert C.load(run / C.CHECKPOINT)["frames"] == 256
    assert [s for s, _ in _csv(run, "reward/total")] == [128, 256]


def test_bounds_loss_pulls_a_mean_outside_the_action_box_back():
    from tensordict import TensorDict

    from tactiskill.objectives.policy import BoundsLoss, ComposeAction, make_actor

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
    from tactiskill.objectives.policy import make_critic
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
    from tactiskill.objectives.policy import CriticNet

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
    from tactiskill.objectives.policy import make_actor, make_critic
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
    algo.critic_lr = None  # null: one schedule for both
    optim = make_optimizer(loss, algo)
    LRSchedule(optim, "adaptive", 3e-4, kl_target=0.01).step(kl=1.0, progress=0.1)
    assert [g["lr"] for g in optim.param_groups] == pytest.approx([2e-4, 2e-4])


def test_analytic_kl_is_the_exact_gaussian_kl_and_selectable():
    from tactiskill.objectives.policy import ResidualNormal
    from tactiskill.objectives.ppo import gaussian_kl, kl_key

    torch.manual_seed(0)
    mu0, s0, mu1, s1 = torch.randn(64, 12), torch.rand(64, 12) + 0.1, torch.randn(64, 12), torch.rand(64, 12) + 0.1
    new = ResidualNormal(mu1, s1)
    by_hand = (torch.log(s0 / s1) + (s1 ** 2 + (mu1 - mu0) ** 2) / (2 * s0 ** 2) - 0.5).sum(-1).mean()
    assert torch.allclose(gaussian_kl(new, mu0, s0), by_hand)
    assert gaussian_kl(ResidualNormal(mu0, s0), mu0, s0).item() == 0.0
    gate = torch.zeros(64, 12)
    gate[:, :3] = 1.0  # a gated distribution counts only the gate's dims
    part = (torch.log(s0 / s1) + (s1 ** 2 + (mu1 - mu0) ** 2) / (2 * s0 ** 2) - 0.5)[:, :3].sum(-1).mean()
    assert torch.allclose(gaussian_kl(ResidualNormal(mu1, s1, gate=gate), mu0, s0), part)
    assert kl_key(OmegaConf.create({})) == "kl_approx"
    assert kl_key(OmegaConf.create({"kl_estimator": "analytic"})) == "kl"
    with pytest.raises(KeyError, match="algo.kl_estimator"):
        kl_key(OmegaConf.create({"kl_estimator": "exact"}))


# joint -> finger layout of one hand's 12 finger joints (names only carry the finger)
JOINTS = ["thumb_yaw", "thumb_pitch", "thumb_a", "thumb_b", "index_a", "index_b", "middle_a", "middle_b",
          "ring_a", "ring_b", "pinky_a", "pinky_b"]


def _joint_finger() -> torch.Tensor:
    from tactiskill.envs.tracking_env import FINGERS

    return torch.tensor([FINGERS.index(n.split("_")[0]) for n in JOINTS])


def test_free_gated_residual_prior_spares_the_pressing_fingers():
    from tensordict import TensorDict

    from tactiskill.envs.tracking_env import FINGERS
    from tactiskill.objectives.policy import ResidualPrior

    joint_finger = _joint_finger()
    f_human = torch.zeros(2, 10)
    f_human[0, FINGERS.index("index")] = 2.0  # hand 0 of world 0 presses with the index
    td = TensorDict({K.TACTILE_TARGET: f_human}, [2])
    mu = torch.ones(2, 24)
    free = ResidualPrior(joint_finger, 2, wrist=False, gate="free", tau=0.3)
    assert free(td, mu).item() == pytest.approx((22 + 24) / 2)  # the two index joints of world 0 are exempt
    assert ResidualPrior(joint_finger, 2, wrist=False).forward(td, mu).item() == pytest.approx(24.0)
    wrist = ResidualPrior(joint_finger, 2, wrist=True, gate="free")
    assert wrist(td, torch.ones(2, 36)).item() == pytest.approx((34 + 36) / 2)  # wrist dims always weighed
    with pytest.raises(KeyError, match="residual_l2_gate"):
        ResidualPrior(joint_finger, 1, wrist=False, gate="contact")


def test_contact_gate_keeps_free_fingers_on_the_base(synth_root):
    from tactiskill.envs.factory import make_env
    from tactiskill.envs.tracking_env import FINGERS
    from tactiskill.evaluate import _base_only
    from tactiskill.objectives.policy import BoundsLoss, ComposeAction, ContactGate, residual_net
    from tactiskill.train import build_policy

    jf = _joint_finger()
    joints = JOINTS
    f = torch.zeros(2, 5)
    d = torch.full((2, 5), 0.05)
    f[0, FINGERS.index("index")] = 2.0  # world 0 presses with the index
    d[1, FINGERS.index("thumb")] = 0.004  # world 1's human thumb is about to touch
    w = ContactGate(jf, 1, wrist=False, tau=0.3, distance=0.01, floor=0.0)(f, d)
    assert w[0].tolist() == [1.0 if j.startswith("index") else 0.0 for j in joints]
    assert w[1].tolist() == [1.0 if j.startswith("thumb") else 0.0 for j in joints]
    floor = ContactGate(jf, 1, wrist=True, tau=0.3, distance=0.01, floor=0.25)(f, d)
    assert floor.shape == (2, 18) and floor[0, 0].item() == 0.25 and floor[0, 12:].tolist() == [1.0] * 6
    compose = ComposeAction(1, finger_scale=0.5, wrist_scale=1.0, wrist=False, gated=True)
    base, res = torch.zeros(2, 18), torch.full((2, 12), 0.4)
    out = compose(base, res, w)
    assert torch.equal(out[:, :12], 0.2 * w) and torch.equal(out[:, 12:], base[:, 12:])
    base[:, :12] = 0.9  # the bounds penalty sees the gated command: only the gated-on dims leave the box
    loss, frac = BoundsLoss(compose)(base, res, w)
    assert loss.item() == pytest.approx((2 + 4) * 0.1 ** 2 / 2, rel=1e-4) and frac.item() == pytest.approx(6 / 36)
    with pytest.raises(ValueError, match="gate_floor"):
        ContactGate(jf, 1, wrist=False, tau=0.3, distance=0.01, floor=1.5)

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
        base_cmd = _base_only(policy)(td.clone())[K.ACTION]
    fingers = td[K.ACTION].reshape(4, 1, 18)[..., :12].reshape(4, 12)
    free = gate == 0
    assert torch.equal(fingers[free], base_cmd.reshape(4, 1, 18)[..., :12].reshape(4, 12)[free])
    assert (fingers[~free] != base_cmd.reshape(4, 1, 18)[..., :12].reshape(4, 12)[~free]).all()
    # the likelihood counts only the dims that reach the env: gated-off samples leave PPO's ratio alone
    from tactiskill.objectives.policy import ResidualNormal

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


def test_grip_synergy_squeezes_the_pressing_fingers_in_the_human_pattern(synth_root):
    from tensordict import TensorDict
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from tactiskill.envs.factory import make_env
    from tactiskill.envs.tracking_env import FINGERS
    from tactiskill.evaluate import _base_only
    from tactiskill.objectives.policy import ComposeAction, GripSynergy, ResidualPrior, residual_net
    from tactiskill.train import build_policy, export_dict

    jf = _joint_finger()
    flex = torch.tensor([0.0 if "yaw" in j else 1.0 for j in JOINTS])
    lo, hi = torch.full((12,), -0.5), torch.full((12,), 1.5)  # 2 rad range: 1 action unit per rad
    grip = GripSynergy(jf, flex, lo, hi, 1, scale=0.05)
    compose = ComposeAction(1, finger_scale=0.25, wrist_scale=1.0, wrist=False, grip=grip)
    assert compose.dim == 13
    f = torch.zeros(2, 5)
    f[:, FINGERS.index("thumb")] = 8.0
    f[:, FINGERS.index("index")] = 2.0
    base, res = torch.zeros(2, 18), torch.zeros(2, 13)
    res[0, 12] = 1.0  # world 0 squeezes one grip unit, world 1 none
    out = compose(base, res, f)
    expect = torch.tensor([0.0 if "yaw" in j else 0.05 * {"thumb": 8.0, "index": 2.0}.get(j.split("_")[0], 0.0)
                           for j in JOINTS])
    assert torch.allclose(out[0, :12], expect) and torch.equal(out[1], base[1])
    assert out[0, 0] == 0.0 and (out[0, 6:12] == 0).all()  # the yaw and the unpressed fingers do not move
    with pytest.raises(ValueError, match="tactile target"):
        compose.unclamped(base, res)
    with pytest.raises(ValueError, match="grip_scale"):
        GripSynergy(jf, flex, lo, hi, 1, scale=0.0)
    # the free-finger prior leaves the grip unit alone: it acts only where the human presses
    td = TensorDict({K.TACTILE_TARGET: f}, [2])
    prior = ResidualPrior(jf, 1, wrist=False, gate="free", tau=0.3, grip=True)
    mu = torch.zeros(2, 13)
    mu[:, 12] = 3.0
    assert prior(td, mu).item() == 0.0

    # through the config: one more actor output per hand, a zero grip unit is the base, the export rebuilds it
    cfg = compose_config([f"dataset.root={synth_root}", "dataset.split=null", "algo.residual.grip_scale=0.05", *CHEAP])
    env = make_env(cfg=cfg, num_envs=4, seed=0)
    policy, actor, compose = build_policy(cfg, env)
    last = [m for m in residual_net(actor).modules() if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        last.weight.zero_()
        last.bias.zero_()
        td = env.reset()
        for _ in range(60):  # until some world's human presses
            if (td[K.TACTILE_TARGET] > 1.0).any():
                break
            td = env.step(policy(td))["next"]
        assert (td[K.TACTILE_TARGET] > 1.0).any()
        zero = policy(td.clone())
        assert zero[K.RESIDUAL].shape == (4, 13)
        assert torch.equal(zero[K.ACTION], _base_only(policy)(td.clone())[K.ACTION])
        last.bias[12] = 0.5
        squeezed = policy(td.clone())[K.ACTION].reshape(4, 18)[:, :12]
    pressing = td[K.TACTILE_TARGET].reshape(4, 5)[:, env.base_env.joint_finger] > 0.0
    flexion = env.base_env.flex_mask.bool().expand(4, 12)
    closed = squeezed - zero[K.ACTION].reshape(4, 18)[:, :12]
    assert (closed[pressing & flexion] >= 0).all() and (closed[pressing & flexion] > 0).any()
    assert (closed[~pressing] == 0).all()
    rebuilt = actor_from_export(export_dict(cfg, env, actor))
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        assert torch.equal(rebuilt(zero.clone())[K.RESIDUAL], actor(zero.clone())[K.RESIDUAL])
    with pytest.raises(ValueError, match="grip_scale"):
        build_policy(compose_config([f"dataset.root={synth_root}", "algo.residual.grip_scale=-1", *CHEAP]), env)


def test_correlated_noise_keeps_the_marginal_and_correlates_consecutive_draws(synth_root):
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from tactiskill.envs.factory import make_env
    from tactiskill.objectives.policy import CorrelatedNoise, ResidualNormal, actor_from_export
    from tactiskill.train import build_policy, export_dict

    torch.manual_seed(0)
    noise = CorrelatedNoise(12, rho=0.9)
    x = torch.stack([noise(torch.zeros(512, 18)) for _ in range(200)])  # [T, worlds, dims]
    assert x.shape == (200, 512, 12)
    assert abs(x.std().item() - 1.0) < 0.03 and abs(x.mean().item()) < 0.03  # the marginal stays N(0, 1)
    lag1 = (x[1:] * x[:-1]).mean().item() / x.var().item()
    lag10 = (x[10:] * x[:-10]).mean().item() / x.var().item()
    assert abs(lag1 - 0.9) < 0.02 and abs(lag10 - 0.9 ** 10) < 0.04
    assert noise(torch.zeros(3, 18)).shape == (3, 12)  # a new batch shape restarts the process
    for bad in (1.0, -0.1):
        with pytest.raises(ValueError, match="noise_rho"):
            CorrelatedNoise(12, bad)
    # a noise-driven sample is loc + scale * noise, scored by the plain normal's log-probability
    loc, scale, eps = torch.randn(4, 12), torch.rand(4, 12) + 0.1, torch.randn(4, 12)
    dist = ResidualNormal(loc, scale, noise=eps)
    a = dist.rsample()
    assert torch.allclose(a, loc + scale * eps)
    assert torch.allclose(dist.log_prob(a), torch.distributions.Normal(loc, scale).log_prob(a).sum(-1))

    # through the config: the collector's residual follows the AR(1) draws; the deterministic policy ignores them
    cfg = compose_config([f"dataset.root={synth_root}", "dataset.split=null", "algo.residual.noise_rho=0.9", *CHEAP])
    env = make_env(cfg=cfg, num_envs=4, seed=0)
    policy, actor, _ = build_policy(cfg, env)
    draws = []
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        td = env.reset()
        for _ in range(3):
            td = policy(td)
            assert torch.allclose(td[K.RESIDUAL], td["loc"] + td["scale"] * td[K.RESIDUAL_NOISE])
            draws.append(td[K.RESIDUAL_NOISE].clone())
            td = env.step(td)["next"]
    assert not torch.equal(draws[0], draws[1])
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        out = policy(td.clone())
        assert torch.equal(out[K.RESIDUAL], out["loc"])
        rebuilt = actor_from_export(export_dict(cfg, env, actor))
        assert torch.equal(rebuilt(out.clone())[K.RESIDUAL], out["loc"])
    with pytest.raises(ValueError, match="noise_rho"):
        build_policy(compose_config([f"dataset.root={synth_root}", "algo.residual.noise_rho=1.5", *CHEAP]), env)


@pytest.mark.parametrize("extra", [[], ["algo.residual.gate=contact", "algo.residual.noise_rho=0.9",
                                        "algo.residual.grip_scale=0.15"]])
def test_minibatches_carry_every_key_the_loss_and_penalties_read(synth_root, extra):
    """The update minibatches only ``minibatch_keys`` of the batch; the loss, the KL and both penalties
    computed on that selection equal those on the full batch (a missing key would raise, a wrong one
    change the numbers)."""
    from tactiskill.envs.factory import make_env
    from tactiskill.objectives.ppo import minibatch_keys, minibatch_loss
    from tactiskill.train import _collector, build_policy, make_learner

    torch.manual_seed(0)
    cfg = compose_config([f"dataset.root={synth_root}", "dataset.split=null", "env.num_envs=4",
                          "algo.frames_per_batch=64", *extra, *CHEAP])
    env = make_env(cfg=cfg, seed=0)
    policy, actor, compose = build_policy(cfg, env)
    learner = make_learner(cfg, env, actor, compose)
    col = _collector(cfg, env, policy, 64)
    batch = next(iter(col)).clone()
    col.shutdown()
    with torch.no_grad():
        learner.gae(batch)
    keys = minibatch_keys(learner.loss, batch)
    assert len(keys) < len(list(batch.keys(True, True))) and ("next", K.OBSERVATION) not in keys
    if extra:
        assert K.RESIDUAL_GATE in keys
    outs = [minibatch_loss(td.reshape(-1)[:32], learner.loss, learner.bounds, learner.prior)[1]
            for td in (batch, batch.select(*keys))]
    for k in ("loss_objective", "loss_critic", "kl_approx", "kl", "loss_bounds", "loss_residual_l2"):
        assert torch.equal(outs[0][k], outs[1][k]), k
    env.close()

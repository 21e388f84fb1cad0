"""The grasp search in the physics (``dataset.grasp_search``): its weights, its rigid wrist offset, and a
real search over the test dataset, cached and applied to the env's reference."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from tactiskill import timing
from tactiskill.envs import grasp_search as GS
from tactiskill.envs.factory import make_env
from tactiskill.sim import geometry as G
from tactiskill.sim.objects import cache_dir

from .conftest import env_cfg, joint_finger


def test_the_weight_ramps_up_before_the_first_contact_and_down_after_the_last():
    contact = np.zeros((120, 5), dtype=bool)
    contact[30:60, 1] = True
    w = GS.blend(contact, rate_hz=60.0, ramp_s=0.25)  # a 15-frame ramp
    assert w[:15].max() == 0.0 and w[15] == 0.0
    assert w[22] == pytest.approx(7 / 15)
    assert (w[30:60] == 1.0).all()
    assert w[67] == pytest.approx(7 / 15) and (w[74:] == 0.0).all()
    assert (GS.blend(np.zeros((50, 5), dtype=bool), 60.0, 0.25) == 0).all()


def _bank(t=20, h=1, seed=0):
    g = torch.Generator().manual_seed(seed)
    quat = torch.nn.functional.normalize(torch.randn(1, t, h, 4, generator=g), dim=-1)
    return SimpleNamespace(wrist_pos=torch.randn(1, t, h, 3, generator=g), wrist_quat=quat,
                           tips=torch.randn(1, t, h, 5, 3, generator=g), bodies=torch.randn(1, t, h, 17, 3, generator=g),
                           q_cmd=torch.randn(1, t, h, 12, generator=g))


def test_the_offset_moves_the_wrist_in_its_own_frame_and_the_hand_rigidly_with_it():
    bank = _bank()
    base = {k: getattr(bank, k)[0].clone() for k in GS.MOVED}
    w = torch.zeros(20, 1)
    w[10:] = 1.0
    theta = torch.tensor([0.01, -0.02, 0.03, 0.1, -0.2, 0.15, 0.05, 0.1, -0.1, 0.0, 0.2, -0.07], dtype=torch.float64)
    flex = torch.tensor([0.0] + [1.0] * 11)
    GS.apply_offset(bank, 0, base, theta, w, joint_finger(), flex)
    for k, v in base.items():  # weight 0: untouched
        assert torch.equal(getattr(bank, k)[0, :10], v[:10]), k
    q0 = base["wrist_quat"][10:, 0].numpy().astype(np.float64)
    dp_world = G.rotate(q0, np.broadcast_to(theta[:3].numpy(), (10, 3)))
    np.testing.assert_allclose(bank.wrist_pos[0, 10:, 0].numpy(), base["wrist_pos"][10:, 0].numpy() + dp_world, atol=1e-5)
    turn = G.from_axis_angle(np.broadcast_to(theta[3:6].numpy() / np.linalg.norm(theta[3:6].numpy()), (10, 3)),
                             np.full(10, np.linalg.norm(theta[3:6].numpy())))
    np.testing.assert_allclose(np.abs((bank.wrist_quat[0, 10:, 0].numpy() * G.mul(q0, turn)).sum(-1)), 1.0, atol=1e-5)

    def local(pos, quat, pts):  # the points in the wrist's frame
        return G.rotate(np.repeat(G.conj(quat.numpy())[:, :, None], pts.shape[2], 2), (pts - pos[:, :, None]).numpy())

    for k in ("tips", "bodies"):
        np.testing.assert_allclose(local(bank.wrist_pos[0], bank.wrist_quat[0], getattr(bank, k)[0]),
                                   local(base["wrist_pos"], base["wrist_quat"], base[k]), atol=1e-5)
    extra = (bank.q_cmd[0, 10:, 0] - base["q_cmd"][10:, 0]).numpy()
    want = theta[6:11].numpy()[joint_finger().numpy()] * flex.numpy()
    want[0] = theta[11]  # the thumb's yaw (not a flexion joint) turns by its own parameter
    np.testing.assert_allclose(extra, np.broadcast_to(want, extra.shape), atol=1e-6)


def test_the_yaml_node_the_dataclass_and_the_migration_agree_on_the_defaults():
    from dataclasses import asdict

    from omegaconf import OmegaConf

    from tactiskill.config import compose_config
    from tactiskill.migrate import migrate_config

    node = OmegaConf.to_container(compose_config([]).dataset.grasp_search, resolve=True)
    assert node == asdict(GS.SearchConfig())
    assert migrate_config({"config_version": 9})["dataset"]["grasp_search"] == node  # a config from before the search
    assert node["iters"] == 0  # off by default
    bench = OmegaConf.to_container(compose_config(["dataset=bench"]).dataset.grasp_search, resolve=True)
    assert bench == node  # the ablation study's references as retargeted


def test_a_search_config_out_of_range_is_refused_naming_the_node():
    with pytest.raises(ValueError, match="dataset.grasp_search"):
        GS.SearchConfig(iters=1, samples=4, elites=4)
    with pytest.raises(ValueError, match="dataset.grasp_search"):
        GS.SearchConfig(pos_std=0.0)
    with pytest.raises(ValueError, match="dataset.grasp_search.base.*'imitator'"):
        GS.SearchConfig(base="imitator")


def test_a_corrupt_cached_result_is_searched_again_and_replaced_atomically(tmp_path):
    path = tmp_path / "key.json"
    path.write_text("{not json")
    calls = []
    res, new = GS.load_or_search(path, lambda: calls.append(1) or {"theta": [0.0], "cost": 1.0})
    assert new and calls == [1] and json.loads(path.read_text()) == res
    again, new = GS.load_or_search(path, lambda: calls.append(1) or {})
    assert not new and again == res and calls == [1]
    assert [p.name for p in tmp_path.iterdir()] == ["key.json"]  # no temporary file left behind


def test_restarts_search_from_successive_seeds_each_cached_and_keep_the_lowest_cost(tmp_path, monkeypatch):
    """restarts=3 runs the single search from seeds 0, 1, 2 (one cache file each, the key without the
    number of restarts) and applies the one of lowest cost; fewer restarts read the same files."""
    costs = {0: 3.0, 1: 1.0, 2: 2.0}
    calls = []

    def fake_search(env, scfg, contact, rate_hz, label="", law=None):
        calls.append((scfg.seed, env))
        assert scfg.restarts == 1  # each restart is one single search
        return {"theta": [0.01 * (scfg.seed + 1)] + [0.0] * 11, "cost": costs[scfg.seed], "cost_none": 5.0}

    monkeypatch.setattr(GS, "search", fake_search)
    closed = SimpleNamespace(close=lambda: None)

    def apply(restarts):
        bank = _bank()
        bank.ids, bank.length, bank.contact = ["seq"], torch.tensor([20]), torch.ones(1, 20, 1, 5, dtype=torch.bool)
        base = GS.reference_fields(bank, 0)
        scfg = GS.SearchConfig(iters=1, restarts=restarts)
        keys = [[GS.search_key("demo", run, GS.EnvConfig(), {}) for run in scfg.runs()]]
        res = GS.apply_searched(bank, scfg, keys, lambda d, seed: closed, joint_finger(), torch.ones(12), 60.0, tmp_path)
        return res[0], bank.wrist_pos[0] - base["wrist_pos"], keys[0]

    res, moved, keys = apply(3)
    assert [c[0] for c in calls] == [0, 1, 2] and len(set(keys)) == 3 and len(list(tmp_path.glob("*.json"))) == 3
    assert res["restart"] == 1 and res["cost"] == 1.0 and res["theta"][0] == pytest.approx(0.02)
    assert moved.norm(dim=-1).max().item() == pytest.approx(0.02, rel=1e-4)  # seed 1's 2 cm, not seed 0's
    res, _, keys2 = apply(2)
    assert len(calls) == 3 and keys2 == keys[:2] and res["restart"] == 1  # read from the cache
    res, _, _ = apply(1)
    assert len(calls) == 3 and res["restart"] == 0 and res["cost"] == 3.0
    with pytest.raises(ValueError, match="restarts"):
        GS.SearchConfig(restarts=0)


def test_an_unknown_search_option_is_refused(synth_root):
    with pytest.raises(KeyError, match="dataset.grasp_search.*nonsense"):
        make_env(cfg=env_cfg(synth_root, "inspire", "+dataset.grasp_search.nonsense=1"), num_envs=2)


def test_the_search_runs_in_the_physics_is_cached_and_moves_the_reference(synth_root, monkeypatch):
    search = ["dataset.grasp_search.iters=2", "dataset.grasp_search.samples=4", "dataset.grasp_search.elites=2"]
    cfg = lambda: env_cfg(synth_root, "inspire", "dataset.max_sequences=1", *search)
    plain = make_env(cfg=env_cfg(synth_root, "inspire", "dataset.max_sequences=1"), eval_mode=True, per_demo=True).base_env
    real, replayed = GS.search, {}

    def search_and_replay(env, scfg, contact, rate_hz, label="", law=None):  # the recorded costs are the physics' own
        res = real(env, scfg, contact, rate_hz, label, law)
        thetas = torch.tensor(res["theta"], dtype=torch.float64).expand(scfg.samples, -1).clone()
        thetas[0] = 0.0
        replayed["cost"] = GS._rollout_cost(env, GS.reference_fields(env.bank, 0), thetas,
                                            GS.weights(contact, rate_hz, scfg.ramp_s), env.cfg,
                                            GS.first_contact(contact), scfg.force_weight)
        spread = scfg.spread(env.num_hands)
        on = spread > 0  # the yaw is not searched by default
        assert not thetas[1][~on].any()
        replayed["prior"] = scfg.prior * float(((thetas[1][on] / spread[on]) ** 2).mean())
        return res

    monkeypatch.setattr(GS, "search", search_and_replay)
    folder = cache_dir() / "grasp_search"
    before = set(folder.glob("*.json")) if folder.is_dir() else set()
    timing.reset()
    env = make_env(cfg=cfg(), eval_mode=True, per_demo=True).base_env
    assert timing.phases()["grasp search"] > 0  # its own phase in the run's wall time
    new = set(folder.glob("*.json")) - before
    assert len(new) == 1
    res = json.loads(next(iter(new)).read_text())
    assert np.isfinite(res["cost"]) and res["cost"] <= res["cost_none"]
    assert float(replayed["cost"][0]) == pytest.approx(res["cost_none"], rel=1e-9)
    assert float(replayed["cost"][1]) + replayed["prior"] == pytest.approx(res["cost"], rel=1e-9)
    # the env's reference is the plain one moved by the recorded offset, the posture and the object untouched
    want = SimpleNamespace(**{k: getattr(plain.bank, k).clone() for k in GS.MOVED})
    contact = plain.bank.contact[0, : int(plain.bank.length[0])].numpy()
    GS.apply_offset(want, 0, GS.reference_fields(plain.bank, 0), torch.tensor(res["theta"], dtype=torch.float64),
                    GS.weights(contact, 60.0, 0.25), plain.joint_finger, plain.flex_mask)
    for k in GS.MOVED:
        assert torch.equal(getattr(env.bank, k), getattr(want, k)), k
    assert torch.equal(env.bank.q, plain.bank.q) and torch.equal(env.bank.obj_pos, plain.bank.obj_pos)

    def refuse(*a, **k):
        raise AssertionError("searched again although the result is cached")

    monkeypatch.setattr(GS, "search", refuse)
    again = make_env(cfg=cfg(), eval_mode=True, per_demo=True).base_env
    assert torch.equal(again.bank.wrist_pos, env.bank.wrist_pos) and torch.equal(again.bank.q_cmd, env.bank.q_cmd)


def test_the_force_search_rolls_out_the_force_base_and_leaves_the_flexion_to_its_loop(synth_root):
    """dataset.grasp_search.base=force: the search's rollout commands what ForceBase commands, step for step
    in the physics (the same law, the run's base.* settings); the extra flexion is not searched; and a search
    for the force base under another base is refused, naming both options."""
    from omegaconf import OmegaConf

    from tactiskill import keys as K
    from tactiskill.envs.demos import build_bank
    from tactiskill.envs.factory import env_config, load_demos, manifest_objects, search_force_law
    from tactiskill.envs.tracking_env import HandObjectTrackingEnv
    from tactiskill.policies.bases import ForceBase
    from tactiskill.rewards.composer import RewardComposer
    from tactiskill.sim.inspire import joint_names

    cfg = env_cfg(synth_root, "inspire", "dataset.max_sequences=1", "base=force", "base.gain=0.05",
                  "dataset.grasp_search.base=force", "dataset.grasp_search.samples=4", "dataset.grasp_search.elites=2")
    scfg = GS.SearchConfig(**{k: v for k, v in cfg.dataset.grasp_search.items()})
    law = search_force_law(cfg, scfg)
    assert law.gain == 0.05 and law.ceiling == cfg.base.ceiling
    spread = scfg.spread(1)
    assert not spread[6:11].any() and spread[:6].all()  # the depth is the loop's, the wrist is searched
    ds, demos = load_demos(cfg)  # the search's env: four worlds of one sequence, the evaluation's settings
    bank = build_bank(demos[:1] * 4, ("right",), joint_names(), mesh_root=ds.root)
    manifest_objects(bank, ds)
    env = HandObjectTrackingEnv(bank, 4, RewardComposer(OmegaConf.to_container(cfg.reward.terms, resolve=True)),
                                GS.search_env_config(env_config(cfg)), seed=0, num_threads=1)
    base = ForceBase(env, **{k: v for k, v in cfg.base.items() if k not in ("kind", "checkpoint")})
    td, state, pressed, flexed = env.reset(), {}, 0.0, 0.0
    with torch.no_grad():
        for step in range(int(env.bank.length.min()) - 1):
            a = GS._command(env, td, law, state)
            is_init = torch.full((env.num_envs, 1), step == 0)
            assert torch.equal(a, base(env.demo_idx, env.frame, td[K.F_SIM], is_init)), step
            td = env.step(env.full_action_spec.zero().set(K.ACTION, a))["next"]
            pressed, flexed = max(pressed, float(td[K.F_SIM].max())), max(flexed, float(state["offset"].abs().max()))
    assert pressed > 0.5 and flexed > 0.01  # the loop acted on real contact forces

    contact = env.bank.contact[0, : int(env.bank.length[0])].numpy()
    res = GS.search(env, GS.SearchConfig(iters=1, samples=4, elites=2, base="force"), contact, 60.0, "t", law)
    assert np.isfinite(res["cost"]) and res["cost"] <= res["cost_none"] and not any(res["theta"][6:11])
    with pytest.raises(ValueError, match="base=force"):
        GS.search(env, GS.SearchConfig(iters=1, samples=4, elites=2, base="force"), contact, 60.0)
    with pytest.raises(ValueError, match=r"grasp_search.base=force.*'replay'.*add base=force"):
        make_env(cfg=env_cfg(synth_root, "inspire", "dataset.max_sequences=1", "dataset.grasp_search.iters=1",
                             "dataset.grasp_search.base=force"), num_envs=2)


def test_a_sequences_search_key_does_not_change_with_the_sequences_beside_it():
    """The key holds the mass and friction of the demo's own objects: a sequence searched in one bank is read
    from the cache in another that holds other objects too, and a change of its own object's mass searches again."""
    from tactiskill.envs.factory import search_extra
    from tactiskill.retarget.retarget import RetargetConfig

    rcfg, scfg = RetargetConfig(), GS.SearchConfig(iters=1)
    alone = SimpleNamespace(demo_objects=[{"cube": None}], obj_mass={"cube": 0.1}, obj_friction={"cube": None})
    beside = SimpleNamespace(demo_objects=[{"plate": None}, {"cube": None}], obj_mass={"cube": 0.1, "plate": 0.3},
                             obj_friction={"cube": None, "plate": 1.0})
    key = lambda bank, d: GS.search_key("demo", scfg, GS.EnvConfig(), search_extra(bank, d, rcfg, None))  # noqa: E731
    assert key(alone, 0) == key(beside, 1)
    assert key(beside, 0) != key(beside, 1)
    heavier = SimpleNamespace(**{**vars(alone), "obj_mass": {"cube": 0.2}})
    assert key(heavier, 0) != key(alone, 0)

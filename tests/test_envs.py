"""The tracking env: specs, transform contracts, observation sizes, reward options, replay."""

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from tactiskill import keys as K
from tactiskill.envs.factory import make_env
from tactiskill.envs.transforms import observation_transforms
from .conftest import env_cfg

ROBOTS = {"inspire": (376, 425), "inspire_left": (376, 425), "inspire_bimanual": (752, 850)}


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def env(request, synth_root):
    return request.param, make_env(cfg=env_cfg(synth_root, request.param), num_envs=4)


def test_check_env_specs_and_paper_observation_sizes(env):
    robot, e = env
    check_env_specs(e)
    td = e.reset()
    actor, critic = ROBOTS[robot]
    assert td[K.OBSERVATION].shape == (4, actor)
    assert td[K.CRITIC_OBSERVATION].shape == (4, critic)
    assert e.action_spec.shape == (4, 18 * (2 if "bimanual" in robot else 1))
    assert e.mj_model.nu == e.action_spec.shape[-1]
    # the actor's tactile slot (last, 5 per hand) is the human force target at the current frame (paper §4.2)
    h = e.base_env.num_hands
    f_human = e.base_env.ref("f_human").reshape(4, 5 * h)
    torch.testing.assert_close(td[K.OBSERVATION][:, -5 * h:], f_human)
    torch.testing.assert_close(td[K.TACTILE_TARGET], f_human)


def test_transforms_add_their_keys_at_reset_and_work_on_a_bare_tensordict(env):
    _, e = env
    td = e.reset()
    base = e.base_env
    bare = TensorDict({k: v for k, v in td.items() if k in base.observation_spec.keys()}, batch_size=td.batch_size)
    out = bare.clone()
    for t in observation_transforms(base.bank, ["proprio", "future_ref", "bps", "tactile_target"],
                                    ["proprio", "future_ref", "bps", "tactile_target", "privileged"]):
        for k in t.out_keys:
            assert k in td.keys(), k  # present right after reset
            assert k not in out.keys()
        out = t(out)  # each transform works on a plain TensorDict of raw leaves (plus upstream features)
        for k in t.out_keys:
            assert out[k].shape == (4, t.dims[k])
            torch.testing.assert_close(out[k], td[k])


def test_actor_input_never_contains_privileged_keys(synth_root):
    with pytest.raises(ValueError, match="privileged"):
        make_env(cfg=env_cfg(synth_root, "inspire", "obs.actor=[proprio,privileged]"), num_envs=2)
    with pytest.raises(KeyError, match="unknown observation keys"):
        make_env(cfg=env_cfg(synth_root, "inspire", "obs.actor=[proprio,nonsense]"), num_envs=2)


@pytest.mark.parametrize("reward", ["full", "no_bonus", "no_align", "no_safety", "kinematic"])
def test_every_reward_option_composes_and_steps(synth_root, reward):
    e = make_env(cfg=env_cfg(synth_root, "inspire", f"reward={reward}"), num_envs=2)
    td = e.reset()
    td["action"] = e.base_env.base_action()
    out = e.step(td)["next"]
    terms = set(e.base_env.reward.active_terms)
    assert ("guidance" in terms) == (reward in ("full", "no_align", "no_safety"))
    assert ("alignment" in terms) == (reward in ("full", "no_bonus", "no_safety"))
    assert ("safety" in terms) == (reward in ("full", "no_bonus", "no_align"))
    assert ("contact" in terms) == (reward == "kinematic")
    total = sum(out[K.reward_key(t)] for t in terms)
    torch.testing.assert_close(total, out[K.REWARD])
    assert torch.isfinite(out[K.REWARD]).all()


def test_replay_follows_the_reference_hand(synth_root):
    e = make_env(cfg=env_cfg(synth_root, "inspire", "env.terminate_on_object=false", "env.missed_contact=false"),
                 num_envs=2, eval_mode=True)
    base = e.base_env
    td = e.reset()
    tip_err, body_err = [], []
    for _ in range(40):
        td["action"] = base.base_action()
        td = e.step(td)
        nxt = td["next"]
        tip_err.append(torch.linalg.norm(nxt[K.TIP_POS] - base.ref("tips"), dim=-1).mean())
        body_err.append(torch.linalg.norm(nxt[K.BODY_POS] - base.ref("bodies"), dim=-1).mean((0, 1)))
        td = e.step_mdp(td)
    assert torch.stack(tip_err).mean() < 0.02  # the replayed hand stays within 2 cm of the reference
    # every one of the 17 bodies, the two thumb-base links whose reference comes from forward kinematics
    # at bank build included, follows its reference within 1.5 cm on average
    assert torch.stack(body_err).mean(0).max() < 0.015 and nxt[K.BODY_POS].shape[-2] == 17


def test_unknown_env_option_is_named(synth_root):
    with pytest.raises(KeyError, match="env: unknown option.*'bogus'"):
        make_env(cfg=env_cfg(synth_root, "inspire", "+env.bogus=1"), num_envs=2)


def test_physics_blow_up_terminates_only_that_world(synth_root):
    e = make_env(cfg=env_cfg(synth_root, "inspire"), num_envs=3)
    base = e.base_env
    td = e.reset()
    name = base.bank.obj_names[int(base.demo_idx[1])][0]
    base.backend.qvel[1, base._obj_v[name][:3]] = [80.0, 0.0, 0.0]  # an object launched at 80 m/s
    td["action"] = base.base_action()
    nxt = e.step(td)["next"]
    assert nxt[K.TERMINATED][1].item() and nxt[K.FAILURE_CAUSE][1].item() == 6
    assert not nxt[K.TERMINATED][[0, 2]].any()


def test_gravity_and_friction_curricula(synth_root):
    e = make_env(cfg=env_cfg(synth_root, "inspire", "dataset.max_sequences=4"), num_envs=4)
    be, m = e.base_env, e.base_env.mj_model
    assert be.physics_scales() == (0.0, 3.0) and m.opt.gravity[2] == 0.0
    g0 = be._friction0
    be.env_steps = 960
    be._apply_curricula()
    assert be.physics_scales() == (0.5, 2.0)
    assert m.opt.gravity[2] == pytest.approx(-9.81 * 0.5)
    np.testing.assert_allclose(m.geom_friction[be._obj_geoms, 0], 2.0 * g0)
    parked = be._parked
    assert parked.any()  # every world parks the objects of the other demos, floated against gravity
    for w in range(4):
        np.testing.assert_allclose(be.backend.xfrc[w, parked[w], 2], m.body_mass[parked[w]] * 9.81 * 0.5)
        np.testing.assert_allclose(be.backend.data(w).xfrc_applied[parked[w], 2], m.body_mass[parked[w]] * 9.81 * 0.5)
    be.env_steps = 10_000
    be._apply_curricula()
    assert be.physics_scales() == (1.0, 1.0) and m.opt.gravity[2] == pytest.approx(-9.81)
    ev = make_env(cfg=env_cfg(synth_root, "inspire", "dataset.max_sequences=4"), num_envs=2, eval_mode=True)
    assert ev.base_env.physics_scales() == (1.0, 1.0) and ev.base_env.mj_model.opt.gravity[2] == pytest.approx(-9.81)
    rough = make_env(cfg=env_cfg(synth_root, "inspire", "dataset.max_sequences=4", "env.object_friction=2.0"), num_envs=2,
                     eval_mode=True)
    for env, mu in ((ev, 1.0), (rough, 2.0)):  # _obj_geoms: the objects' collision geoms
        mm, col = env.base_env.mj_model, env.base_env._obj_geoms
        assert len(col) > 0 and ((mm.geom_contype[col] != 0) | (mm.geom_conaffinity[col] != 0)).all()
        np.testing.assert_allclose(mm.geom_friction[col, 0], mu)


def test_manifest_mass_and_friction_reach_the_simulator_without_new_retargeting(synth_root, tmp_path):
    """Editing an object's mass or friction in the manifest changes the simulated object at the next env
    build, from the same processed-demo cache entry; env.object_friction still overrides every object."""
    import json
    import shutil

    from tactiskill.retarget.process import uncached
    from tactiskill.envs.factory import _retarget, split_ids

    root = tmp_path / "edited"
    shutil.copytree(synth_root, root)
    cfg = env_cfg(root, "inspire", "dataset.max_sequences=1")
    env = make_env(cfg=cfg, num_envs=1, eval_mode=True)
    be = env.base_env
    name = be.bank.all_objects[0]
    body, col = be._obj_body[name], be._obj_geoms
    manifest = json.loads((root / "manifest.json").read_text())
    old_mass = manifest["objects"][name]["mass"]
    assert be.mj_model.body_mass[body] == pytest.approx(old_mass)
    manifest["objects"][name].update(mass=2.5 * old_mass, friction=0.6)
    (root / "manifest.json").write_text(json.dumps(manifest))
    ds, ids = split_ids(cfg)
    assert not uncached(ds, ids, _retarget(cfg)[0])  # the edit needs no new retargeting
    for extra, mu in (((), 0.6), (("env.object_friction=1.7",), 1.7)):
        m = make_env(cfg=env_cfg(root, "inspire", "dataset.max_sequences=1", *extra), num_envs=1,
                     eval_mode=True).base_env.mj_model
        assert m.body_mass[body] == pytest.approx(2.5 * old_mass)
        np.testing.assert_allclose(m.geom_friction[col, 0], mu)


def test_each_manifest_field_of_an_object_changes_the_simulated_model(synth_root, tmp_path):
    """Scale (uniform, per-axis), mass, density and friction, each edited alone in the manifest, reach
    the compiled MuJoCo model: inertia as m·L² (mass kept), the body's mass (density x the scaled
    mesh's volume), the geoms' friction."""
    import json
    import shutil

    import trimesh

    from tactiskill.data.dataset import TactiDexDataset
    from tactiskill.envs.factory import manifest_objects
    from tactiskill.envs.model import build_model

    root = tmp_path / "fields"
    shutil.copytree(synth_root, root)
    be = make_env(cfg=env_cfg(root, "inspire", "dataset.max_sequences=1"), num_envs=1, eval_mode=True).base_env
    name = be.bank.all_objects[0]
    body = be._obj_body[name]
    original = json.loads((root / "manifest.json").read_text())
    mass0, inertia0 = float(be.mj_model.body_mass[body]), np.sort(be.mj_model.body_inertia[body])
    volume = trimesh.load(TactiDexDataset(root).object_mesh(name), force="mesh").volume

    def rebuilt(**fields):
        m = json.loads(json.dumps(original))
        entry = m["objects"][name]
        if "density" in fields:
            entry.pop("mass")
        entry.update(fields)
        (root / "manifest.json").write_text(json.dumps(m))
        manifest_objects(be.bank, TactiDexDataset(root))
        build_model(be)
        return be.mj_model

    m = rebuilt(scale=1.5)
    assert m.body_mass[body] == pytest.approx(mass0)
    np.testing.assert_allclose(np.sort(m.body_inertia[body]), 1.5 ** 2 * inertia0, rtol=1e-3)
    m = rebuilt(scale=[1.0, 1.0, 2.0])
    assert not np.allclose(np.sort(m.body_inertia[body]), inertia0, rtol=1e-2)
    assert rebuilt(mass=3 * mass0).body_mass[body] == pytest.approx(3 * mass0)
    assert rebuilt(density=700.0).body_mass[body] == pytest.approx(700.0 * volume, rel=1e-4)
    np.testing.assert_allclose(rebuilt(friction=0.35).geom_friction[be._obj_geoms, 0], 0.35)

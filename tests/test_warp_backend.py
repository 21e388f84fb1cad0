"""The MuJoCo Warp backend (``env.backend=warp``) on Warp's CPU device against the ``mujoco.rollout``
backend: the same env, the same actions, through a grasp; the env's spec check; divergence flags and
model edits."""

import collections
import contextlib

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs, step_mdp

pytest.importorskip("mujoco_warp", reason="MuJoCo Warp is not installed (pip install -e '.[gpu]')")

from tactiskill import keys as K  # noqa: E402
from tactiskill.envs.factory import make_env  # noqa: E402
from tactiskill.policies.factory import base_only, build_policy, load_imitator  # noqa: E402
from .conftest import env_cfg  # noqa: E402

pytestmark = pytest.mark.slow  # the Warp kernels compile on first use: about a minute on 2 cores

BACKENDS = ("mujoco", "warp")


@pytest.fixture(scope="module")
def pair(synth_root):
    cfgs = {b: env_cfg(synth_root, "inspire", "env.rsi=false", f"env.backend={b}") for b in BACKENDS}
    envs = {b: make_env(cfg=c, num_envs=2) for b, c in cfgs.items()}
    yield cfgs, envs
    for e in envs.values():
        e.close()


def test_warp_tracks_the_cpu_backend_through_a_grasp(pair):
    """From the same reset, with the base's actions from the CPU run fed to both, 40 control steps from
    just before the human's first press (forces up to ~18 N): the hand and object states agree within
    1e-4 (m / rad) and the finger forces within 0.05 N (measured on a 2-core AMD EPYC: 7e-6 and 0.001 N).
    Why not closer: MuJoCo Warp is single precision (the parked objects sit 3 m away, where float32
    resolves 0.24 µm), and the CPU backend starts each env step's solver cold while Warp keeps its warm
    start, so contact forces agree to the solver's tolerance, not bit for bit. The bounds leave room for
    another CPU's float rounding, not for a different contact."""
    cfgs, envs = pair
    bank = envs["mujoco"].base_env.bank
    f_human = bank.f_human.sum(-1).sum(-1)  # [D, T]
    first = [int(np.flatnonzero(f_human[d].numpy() > 1.0)[0]) for d in range(2)]
    for e in envs.values():
        e.base_env.start_frame = torch.tensor([max(f - 10, 0) for f in first])
    policy = base_only(build_policy(cfgs["mujoco"], envs["mujoco"], load_imitator(cfgs["mujoco"]))[0])
    tds = {b: e.reset() for b, e in envs.items()}
    dq, df, f_max = 0.0, 0.0, 0.0
    for _ in range(40):
        action = policy(tds["mujoco"].clone())[K.ACTION]
        for b, e in envs.items():
            td = tds[b].clone()
            td[K.ACTION] = action
            tds[b] = e.step(td)
        done = tds["mujoco"]["next", "done"] | tds["warp"]["next", "done"]
        assert torch.equal(tds["mujoco"]["next", "done"], tds["warp"]["next", "done"])
        q = {b: e.base_env.backend.qpos for b, e in envs.items()}
        dq = max(dq, float(np.abs(q["mujoco"] - q["warp"]).max()))
        f = {b: tds[b]["next", K.F_SIM] for b in BACKENDS}
        df = max(df, float((f["mujoco"] - f["warp"]).abs().max()))
        f_max = max(f_max, float(f["mujoco"].max()))
        if done.any():
            break
        tds = {b: step_mdp(td) for b, td in tds.items()}
    assert f_max > 2.0, f"the rollout never pressed (max finger force {f_max:.2f} N): not a contact test"
    print(f"max |dqpos| {dq:.2e}, max |dF| {df:.3f} N, max F {f_max:.2f} N")
    assert dq < 1e-4, dq
    assert df < 0.05, df


def test_the_env_spec_check_passes_on_warp(pair):
    check_env_specs(pair[1]["warp"])


def test_a_diverged_world_is_flagged_and_the_others_step_on(pair):
    be = pair[1]["warp"].base_env.backend
    be.reset(np.arange(2))
    be.t.qvel[1] = 1e12  # beyond MuJoCo's mjMAXVAL (the device state; be.qvel is a host snapshot)
    bad = be.step()
    assert bad.tolist() == [False, True] and be.bad_reason[1]  # MuJoCo Warp turns it into NaN: "non-finite state"
    assert np.isfinite(be.qpos[0]).all()
    be.reset([1])
    assert not be.step().any()


def test_model_edits_reach_the_device(pair):
    """The curricula edit gravity and object friction on the host model: the env syncs the device copy."""
    be, m = pair[1]["warp"].base_env.backend, pair[1]["warp"].base_env.mj_model
    g0, fr0 = m.opt.gravity.copy(), m.geom_friction.copy()
    try:
        m.opt.gravity[:] = [0.0, 0.0, -1.0]
        m.geom_friction[:, 0] *= 2.0
        be.sync_model()
        np.testing.assert_allclose(be._m.opt.gravity.numpy()[0], [0.0, 0.0, -1.0])
        np.testing.assert_allclose(be._m.geom_friction.numpy()[0][:, 0], m.geom_friction[:, 0], rtol=1e-6)
    finally:
        m.opt.gravity[:], m.geom_friction[:] = g0, fr0
        be.sync_model()


HOST_READS = ("numpy", "cpu", "item", "tolist", "__bool__", "__float__", "__int__")


@contextlib.contextmanager
def host_reads():
    """Counts, by name, every device-to-host read made while it is open: the tensor methods that copy a
    tensor's data to the host or wait for it (``HOST_READS``) and Warp's ``array.numpy``."""
    import warp as wp

    calls = collections.Counter()
    saved = [(torch.Tensor, n, getattr(torch.Tensor, n)) for n in HOST_READS] + [(wp.array, "numpy", wp.array.numpy)]

    def counting(name, fn):
        def f(self, *a, **k):
            calls[name] += 1
            return fn(self, *a, **k)
        return f

    for owner, name, fn in saved:
        setattr(owner, name, counting(f"{owner.__name__}.{name}", fn))
    try:
        yield calls
    finally:
        for owner, name, fn in saved:
            setattr(owner, name, fn)


def test_the_device_path_reads_nothing_back_to_the_host(pair):
    """With ``env.backend=warp`` the env's state, inputs and sensors stay on the Warp device: an env step
    (inputs written, physics, observation, transforms, reward kernels, terminations, curricula) and a
    partial reset make no device-to-host read. Counted on Warp's CPU device, which runs the same code
    path as cuda:0; the counter itself is checked on the host backend, whose step reads numpy arrays."""
    cfgs, envs = pair
    for backend in BACKENDS:
        env = envs[backend]
        td = env.reset()
        policy = base_only(build_policy(cfgs[backend], env, load_imitator(cfgs[backend]))[0])
        td = step_mdp(env.step(policy(td)))  # warm up (first-call caches)
        with host_reads() as calls:
            for _ in range(5):
                td = step_mdp(env.step(policy(td)))
            env.base_env._reset(TensorDict({"_reset": torch.tensor([[True], [False]])}, batch_size=[2]))
        if backend == "warp":
            assert not calls, f"host reads on the device path: {dict(calls)}"
        else:
            assert calls["Tensor.numpy"] >= 5, dict(calls)  # the rollout backend's reset hands MuJoCo numpy rows
    env = envs["warp"].base_env
    env.reward.check()  # the deferred finiteness check still fires when asked


def test_a_world_whose_constraint_buffer_overflows_is_flagged_with_the_option_to_raise(pair):
    """MuJoCo Warp drops the constraint rows beyond ``njmax``: a world in a grasp with too small a buffer
    is flagged bad, naming ``env.warp_njmax``; the same states with the env's buffers are not."""
    from tactiskill.sim.warp_backend import WarpBackend

    cpu = pair[1]["mujoco"].base_env
    bank = cpu.bank
    f_human = bank.f_human.sum(-1).sum(-1)
    cpu.start_frame = torch.tensor([int(np.flatnonzero(f_human[d].numpy() > 1.0)[0]) + 10 for d in range(2)])
    cpu._reset(None)
    for _ in range(3):
        cpu.backend.step()
    state = cpu.backend.state
    m = cpu.mj_model
    results = {}
    for njmax in (8, cpu.cfg.warp_njmax):
        be = WarpBackend(m, 2, cpu.cfg.substeps, "cpu", nconmax=cpu.cfg.warp_nconmax, njmax=njmax)
        be.reset(np.arange(2), qpos=state[:, 1:1 + m.nq], qvel=state[:, 1 + m.nq:1 + m.nq + m.nv],
                 ctrl=cpu.backend.ctrl, mocap_pos=cpu.backend.mocap_pos, mocap_quat=cpu.backend.mocap_quat)
        be.set_xfrc(cpu.backend.xfrc)
        results[njmax] = (be.step().tolist(), be.bad_reason)
    cpu.start_frame = None
    assert results[8][0] == [True, True], results[8]
    assert all("env.warp_njmax" in r for r in results[8][1])
    assert results[cpu.cfg.warp_njmax][0] == [False, False], results

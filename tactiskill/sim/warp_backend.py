"""Batched physics on MuJoCo Warp (``env.backend=warp``; install ``.[gpu]``): the same compiled
``MjModel`` put on a Warp device (``cuda:0`` for speed, ``cpu`` for development and the equivalence
test) for N worlds, behind :class:`~tactiskill.sim.physics.MujocoBackend`'s interface.

The interface is the CPU backend's, numpy arrays ``[N, ...]`` on the host (``state`` rows of
``mjSTATE_FULLPHYSICS``, ``qpos``/``qvel`` views of them, ``sensordata``, the inputs ``ctrl``,
``mocap_pos``, ``mocap_quat``, ``xfrc``), so the env runs on it unchanged; a step uploads the state and
inputs, runs ``substeps`` of ``mujoco_warp.step`` and downloads the state and sensors (a host round trip
per env step: the device-resident torch path is not built yet). What differs from the CPU backend, and
what this backend does about it:

- **Single precision.** MuJoCo Warp computes in float32, so states and contact forces agree with the CPU
  backend to float32 rounding and the solver's tolerance, not bit for bit (measured through a grasp:
  qpos within 7e-6, finger forces within 0.001 N; ``tests/test_warp_backend.py`` states the bounds).
- **Model edits.** MuJoCo Warp copies the model to the device once; the curricula edit gravity and
  object friction on the host model, so :meth:`WarpBackend.sync_model` copies those two fields again
  (the env calls it after each curriculum change).
- **Divergence.** MuJoCo resets a diverged world; MuJoCo Warp does not. A world whose state is
  non-finite or beyond MuJoCo's ``mjMAXVAL`` (1e10) is flagged in the mask :meth:`step` returns, as the
  CPU backend flags a reset one, and the env re-initialises it.
- **Warm start.** Each world keeps its own solver warm start across steps (the CPU backend starts each
  env step cold); a reset clears it. Only the solver's iteration count depends on it.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .physics import HostRows

_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
MAXVAL = 1e10  # MuJoCo's mjMAXVAL: larger qpos or qvel counts as diverged


def _imports():
    try:
        import mujoco_warp as mjw
        import warp as wp
    except ImportError as e:
        raise ImportError("env.backend=warp needs MuJoCo Warp: pip install -e '.[gpu]' (mujoco-warp, warp-lang)") from e
    wp.config.quiet = True
    return wp, mjw


class WarpBackend(HostRows):
    """Steps ``num_envs`` copies of one ``MjModel`` with MuJoCo Warp on ``device``; all arrays are
    ``[N, ...]`` numpy arrays on the host, as in :class:`~tactiskill.sim.physics.MujocoBackend`."""

    def __init__(self, model: mujoco.MjModel, num_envs: int, substeps: int = 2, device: str = "cpu",
                 nconmax: int | None = None, njmax: int | None = None):
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self._wp, self._mjw = wp, mjw = _imports()
        self.model = m = model
        self.num_envs = n = int(num_envs)
        self.substeps = int(substeps)
        self.device = str(device)
        self.nstate = mujoco.mj_stateSize(m, _FULL)
        if self.nstate != 1 + m.nq + m.nv + m.na:
            raise ValueError(f"WarpBackend: the model's full physics state has {self.nstate} numbers, more than "
                             f"time, qpos, qvel and act ({1 + m.nq + m.nv + m.na}): plugins or history are not supported")
        self._reset_data = d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        with wp.ScopedDevice(self.device):
            self._m = mjw.put_model(m)
            self._d = mjw.put_data(m, d, nworld=n, nconmax=nconmax, njmax=njmax)
        self.state = np.zeros((n, self.nstate))
        self.qpos = self.state[:, 1:1 + m.nq]
        self.qvel = self.state[:, 1 + m.nq:1 + m.nq + m.nv]
        self._act = self.state[:, 1 + m.nq + m.nv:]
        self.sensordata = np.zeros((n, m.nsensordata))
        self.ctrl = np.zeros((n, m.nu))
        self.mocap_pos = np.tile(d.mocap_pos, (n, 1, 1))
        self.mocap_quat = np.tile(d.mocap_quat, (n, 1, 1))
        self.xfrc = np.zeros((n, m.nbody, 6))
        self.bad = np.zeros(n, dtype=bool)
        self.bad_reason = [""] * n
        self._cold = np.ones(n, dtype=bool)  # worlds whose warm start a reset cleared
        self.reset(np.arange(n))

    # -- public API (MujocoBackend's) --------------------------------------------------------
    def step(self, ctrl: np.ndarray | None = None, mocap_pos: np.ndarray | None = None,
             mocap_quat: np.ndarray | None = None) -> np.ndarray:
        """Advance every world by ``substeps`` physics steps; returns the bad-world mask ``[N]``."""
        if self._d is None:
            raise RuntimeError("WarpBackend.step after close()")
        self._set_inputs(ctrl, mocap_pos, mocap_quat)
        wp, mjw, d, m = self._wp, self._mjw, self._d, self.model
        with wp.ScopedDevice(self.device):
            self._upload()
            for _ in range(self.substeps):
                mjw.step(self._m, d)
            self.state[:, 0] = d.time.numpy()
            self.qpos[:] = d.qpos.numpy()
            self.qvel[:] = d.qvel.numpy()
            if m.na:
                self._act[:] = d.act.numpy()
            self.sensordata[:] = d.sensordata.numpy()
        finite = np.isfinite(self.state).all(1) & np.isfinite(self.sensordata).all(1)
        huge = (np.abs(self.qpos) > MAXVAL).any(1) | (np.abs(self.qvel) > MAXVAL).any(1)
        self.bad[:] = ~finite | huge
        for i in np.flatnonzero(self.bad):
            self.bad_reason[i] = "non-finite state" if not finite[i] else "diverged: |qpos| or |qvel| above 1e10"
        return self.bad.copy()

    def reset(self, idx, *args, **kwargs) -> None:
        """:meth:`HostRows.reset` on the host; the next step uploads the rows and clears their warm starts."""
        super().reset(idx, *args, **kwargs)
        idx = np.flatnonzero(idx) if np.asarray(idx).dtype == bool else np.asarray(idx, dtype=int).ravel()
        self._cold[idx] = True

    def sync_model(self) -> None:
        """Copy the host model's gravity and geom friction (what the curricula edit) to the device."""
        wp = self._wp
        with wp.ScopedDevice(self.device):
            self._m.opt.gravity.assign(np.asarray(self.model.opt.gravity, np.float32)[None])
            self._m.geom_friction.assign(np.asarray(self.model.geom_friction, np.float32)[None])

    def close(self) -> None:
        self._d = None
        self._m = None

    # -- internals ---------------------------------------------------------------------------
    def _upload(self) -> None:
        d, m = self._d, self.model
        d.time.assign(self.state[:, 0])
        d.qpos.assign(self.qpos)
        d.qvel.assign(self.qvel)
        if m.na:
            d.act.assign(self._act)
        d.ctrl.assign(self.ctrl)
        d.xfrc_applied.assign(self.xfrc.astype(np.float32))
        if m.nmocap:
            d.mocap_pos.assign(self.mocap_pos.astype(np.float32))
            d.mocap_quat.assign(self.mocap_quat.astype(np.float32))
        if self._cold.any():
            warm = d.qacc_warmstart.numpy()
            warm[self._cold] = 0.0
            d.qacc_warmstart.assign(warm)
            self._cold[:] = False

"""Batched physics on MuJoCo Warp (``env.backend=warp``; install ``.[gpu]``): the same compiled
``MjModel`` put on a Warp device (``cuda:0`` for speed, ``cpu`` for development and the equivalence
test) for N worlds, behind :class:`~tactiskill.sim.physics.MujocoBackend`'s interface.

**Device-resident.** The worlds' state, inputs and sensors live on the device. :attr:`WarpBackend.t`
holds torch tensors that *are* MuJoCo Warp's arrays (``wp.to_torch``, no copy): the env writes the inputs
into them, :meth:`WarpBackend.step_torch` runs ``substeps`` of ``mujoco_warp.step`` and returns the
bad-world mask on the device, :meth:`WarpBackend.reset_torch` re-initialises a subset of worlds on the
device, so an env step makes no host round trip. The host-side numpy interface of the CPU backend
(``qpos``, ``state``, ``sensordata``, ``step(ctrl, ...)``, ``reset(idx, qpos=...)``, ``data(i)``) stays for
rendering, tools and tests: reading one of those arrays copies it from the device (a snapshot:
writing into it changes nothing), and the numpy ``step``/``reset`` upload their inputs first.

What differs from the CPU backend, and what this backend does about it:

- **Single precision.** MuJoCo Warp computes in float32, so states and contact forces agree with the CPU
  backend to float32 rounding and the solver's tolerance, not bit for bit (measured through a grasp:
  qpos within 7e-6, finger forces within 0.001 N; ``tests/test_warp_backend.py`` states the bounds).
- **Model edits.** MuJoCo Warp copies the model to the device once; the curricula edit gravity and
  object friction on the host model, so :meth:`WarpBackend.sync_model` uploads those two fields again
  (the env calls it when a curriculum changes them).
- **Divergence.** MuJoCo resets a diverged world; MuJoCo Warp does not. A world whose state is
  non-finite or beyond MuJoCo's ``mjMAXVAL`` (1e10) is flagged in the mask :meth:`step_torch` returns, as
  the CPU backend flags a reset one, and the env re-initialises it.
- **Fixed buffers.** MuJoCo grows its contact and constraint arrays as needed; MuJoCo Warp allocates
  ``nconmax`` contacts and ``njmax`` constraint rows per world once (``env.warp_nconmax``,
  ``env.warp_njmax``: 128 and 512, against at most 72 contacts and 216 rows seen on the CPU backend in
  the default data's replays) and drops what does not fit. A world whose buffers overflowed is flagged
  bad like a diverged one (its physics is wrong), with the reason in :attr:`bad_reason`.
- **Partial reset.** The reset worlds' state and inputs are written on the device, then one
  ``mujoco_warp.forward`` over all worlds recomputes their sensors; the other worlds keep the sensors
  of their last step (forward changes no state, and their own next step recomputes everything).
- **Warm start.** Each world keeps its own solver warm start across steps (the CPU backend starts each
  env step cold); a reset clears it. Only the solver's iteration count depends on it.
"""

from __future__ import annotations

from types import SimpleNamespace

import mujoco
import numpy as np
import torch

from .physics import host_data, reset_rows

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


class WarpBackend:
    """Steps ``num_envs`` copies of one ``MjModel`` with MuJoCo Warp on ``device``. The state lives on
    the device (:attr:`t`, torch views); the numpy attributes of the CPU backend are host snapshots."""

    def __init__(self, model: mujoco.MjModel, num_envs: int, substeps: int = 2, device: str = "cpu",
                 nconmax: int | None = None, njmax: int | None = None):
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self._wp, self._mjw = wp, mjw = _imports()
        self.model = m = model
        self.num_envs = n = int(num_envs)
        self.substeps = int(substeps)
        self.device = str(device)
        self.torch_device = torch.device(wp.device_to_torch(self.device))
        self.nstate = mujoco.mj_stateSize(m, _FULL)
        if self.nstate != 1 + m.nq + m.nv + m.na:
            raise ValueError(f"WarpBackend: the model's full physics state has {self.nstate} numbers, more than "
                             f"time, qpos, qvel and act ({1 + m.nq + m.nv + m.na}): plugins or history are not supported")
        d0 = mujoco.MjData(m)
        mujoco.mj_forward(m, d0)
        with wp.ScopedDevice(self.device):
            self._m = mjw.put_model(m)
            self._m.opt.warn_overflow = 0  # reported per world in the bad mask instead of printed per step
            self._d = d = mjw.put_data(m, d0, nworld=n, nconmax=nconmax, njmax=njmax)
        self.nconmax, self.njmax = self._d.naconmax // n, self._d.njmax
        of = mjw.OverflowType  # a full buffer drops contacts or constraints: that world's physics is wrong
        self._buffers = int(of.NEFC | of.NJMAX_NNZ | of.BROADPHASE | of.NARROWPHASE | of.CCD | of.HFIELD | of.CONTACT_MATCH
                            | of.NVMAX | of.EPA_HORIZON | of.TACTILE | of.BADQACC)
        v = wp.to_torch
        self.t = SimpleNamespace(
            time=v(d.time), qpos=v(d.qpos), qvel=v(d.qvel), act=v(d.act) if m.na else None, ctrl=v(d.ctrl),
            mocap_pos=v(d.mocap_pos) if m.nmocap else None, mocap_quat=v(d.mocap_quat) if m.nmocap else None,
            xfrc=v(d.xfrc_applied), sensordata=v(d.sensordata), warmstart=v(d.qacc_warmstart), overflow=v(d.overflow))
        dev = self.torch_device
        self._qpos0 = torch.as_tensor(m.qpos0, dtype=torch.float32, device=dev)
        self._bad = torch.zeros(n, dtype=torch.bool, device=dev)
        self._nonfinite = torch.zeros(n, dtype=torch.bool, device=dev)
        self._full = torch.zeros(n, dtype=torch.bool, device=dev)
        self.reset_torch(torch.arange(n, device=dev))

    # -- the device interface (the env's) ----------------------------------------------------
    def step_torch(self) -> torch.Tensor:
        """Advance every world by ``substeps`` physics steps with the inputs in :attr:`t`; returns the
        bad-world mask ``[N]`` on the device."""
        if self._d is None:
            raise RuntimeError("WarpBackend.step after close()")
        wp, mjw = self._wp, self._mjw
        with wp.ScopedDevice(self.device):
            for _ in range(self.substeps):
                mjw.step(self._m, self._d)
        t = self.t
        finite = torch.isfinite(t.qpos).all(1) & torch.isfinite(t.qvel).all(1) & torch.isfinite(t.sensordata).all(1)
        huge = (t.qpos.abs() > MAXVAL).any(1) | (t.qvel.abs() > MAXVAL).any(1)
        full = (t.overflow & self._buffers) != 0  # sticky until the world's reset
        self._nonfinite.copy_(~finite)
        self._full.copy_(full)
        self._bad.copy_(~finite | huge | full)
        return self._bad.clone()

    def reset_torch(self, idx: torch.Tensor, qpos=None, qvel=None, ctrl=None, mocap_pos=None, mocap_quat=None) -> None:
        """Reset the worlds ``idx`` (a long tensor on the device) to the given rows (tensors ``[len(idx), ...]``
        on the device): time 0, ``qpos0`` and zero velocity where not given, ctrl and mocap targets kept
        where not given, warm start cleared; then their sensors are recomputed (see the module docstring)."""
        t, m = self.t, self.model
        f32 = lambda x: torch.as_tensor(x, device=self.torch_device).to(torch.float32)
        t.time[idx] = 0.0
        t.qpos[idx] = self._qpos0 if qpos is None else f32(qpos)
        t.qvel[idx] = 0.0 if qvel is None else f32(qvel)
        if t.act is not None:
            t.act[idx] = 0.0
        if ctrl is not None:
            t.ctrl[idx] = f32(ctrl)
        if m.nmocap and mocap_pos is not None:
            t.mocap_pos[idx] = f32(mocap_pos)
        if m.nmocap and mocap_quat is not None:
            t.mocap_quat[idx] = f32(mocap_quat)
        t.warmstart[idx] = 0.0
        t.overflow[idx] = 0
        keep = torch.ones(self.num_envs, dtype=torch.bool, device=self.torch_device)
        keep[idx] = False
        sens = t.sensordata.clone()
        with self._wp.ScopedDevice(self.device):
            self._mjw.forward(self._m, self._d)
        t.sensordata.copy_(torch.where(keep[:, None], sens, t.sensordata))
        self._bad[idx] = False
        self._nonfinite[idx] = False
        self._full[idx] = False

    def sync_model(self) -> None:
        """Upload the host model's gravity and geom friction (what the curricula edit) to the device."""
        wp = self._wp
        with wp.ScopedDevice(self.device):
            self._m.opt.gravity.assign(np.asarray(self.model.opt.gravity, np.float32)[None])
            self._m.geom_friction.assign(np.asarray(self.model.geom_friction, np.float32)[None])

    def close(self) -> None:
        self._d = None
        self._m = None

    # -- the host interface (MujocoBackend's numpy arrays, as snapshots) ---------------------
    def _host(self, name: str) -> np.ndarray:
        return getattr(self.t, name).cpu().numpy().astype(np.float64)

    qpos = property(lambda self: self._host("qpos"))
    qvel = property(lambda self: self._host("qvel"))
    sensordata = property(lambda self: self._host("sensordata"))
    ctrl = property(lambda self: self._host("ctrl"))
    mocap_pos = property(lambda self: self._host("mocap_pos"))
    mocap_quat = property(lambda self: self._host("mocap_quat"))
    xfrc = property(lambda self: self._host("xfrc"))

    @property
    def state(self) -> np.ndarray:
        t = self.t
        parts = [t.time[:, None], t.qpos, t.qvel] + ([t.act] if t.act is not None else [])
        return torch.cat(parts, 1).cpu().numpy().astype(np.float64)

    @property
    def bad(self) -> np.ndarray:
        return self._bad.cpu().numpy()

    @property
    def bad_reason(self) -> list[str]:
        bad, nonfinite, full = (x.cpu().numpy() for x in (self._bad, self._nonfinite, self._full))
        return ["" if not b else "non-finite state" if nf else
                f"a contact or constraint buffer is full (nconmax {self.nconmax}, njmax {self.njmax} per world: "
                f"raise env.warp_nconmax / env.warp_njmax)" if f else "diverged: |qpos| or |qvel| above 1e10"
                for b, nf, f in zip(bad, nonfinite, full)]

    def step(self, ctrl: np.ndarray | None = None, mocap_pos: np.ndarray | None = None,
             mocap_quat: np.ndarray | None = None) -> np.ndarray:
        """:meth:`step_torch` with host inputs (None: keep the last); returns the bad-world mask as numpy."""
        t, dev = self.t, self.torch_device
        for name, arr in (("ctrl", ctrl), ("mocap_pos", mocap_pos), ("mocap_quat", mocap_quat)):
            if arr is not None:
                getattr(t, name).copy_(torch.as_tensor(np.asarray(arr), device=dev))
        return self.step_torch().cpu().numpy()

    def reset(self, idx, qpos: np.ndarray | None = None, qvel: np.ndarray | None = None,
              ctrl: np.ndarray | None = None, mocap_pos: np.ndarray | None = None,
              mocap_quat: np.ndarray | None = None) -> None:
        """:meth:`reset_torch` with host rows, checked as the CPU backend checks them."""
        idx = reset_rows(self.model, idx, qpos, qvel, ctrl)
        self.reset_torch(torch.as_tensor(idx, device=self.torch_device), qpos, qvel, ctrl, mocap_pos, mocap_quat)

    def set_xfrc(self, xfrc) -> None:
        """Per-world persistent ``xfrc_applied`` [n, nbody, 6] (applied at every substep, kept across resets)."""
        self.t.xfrc.copy_(torch.as_tensor(np.asarray(xfrc), device=self.torch_device))

    def data(self, i: int) -> mujoco.MjData:
        """A fresh host ``MjData`` holding world ``i``'s state and inputs, forwarded (for inspection and
        rendering; editing it does not change the world)."""
        return host_data(self.model, self.state[i], self.ctrl[i], self.xfrc[i], self.mocap_pos[i], self.mocap_quat[i])

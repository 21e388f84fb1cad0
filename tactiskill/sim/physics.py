"""Batched MuJoCo physics: N worlds of one ``MjModel`` stepped by ``mujoco.rollout`` in C++ threads.

Each world is a row of batched arrays: its full physics state (``mjSTATE_FULLPHYSICS``: time, qpos,
qvel, act) and its inputs (ctrl, mocap targets, ``xfrc_applied``). One :meth:`MujocoBackend.step` hands
every row to MuJoCo's rollout thread pool for ``substeps`` steps and reads back the final states and
``sensordata``, with one GIL release per env step. (Stepping N persistent ``MjData`` from Python threads
releases the GIL once per world, and each hand-off costs a thread wake-up comparable to a world's
step: on 2 cores that ran no faster than one thread.) Each env step starts the
solver cold (rollout does not return the warm start; substeps within a step stay warm). The warm start
only changes how many solver iterations a step takes, not the converged result beyond the solver
tolerance: against persistent MjData over 30 env steps with finger contacts, qpos agreed to 3e-6
(tests/test_scene_and_physics.py compares at 1e-9 with the reference also started cold); passing an
estimated warm start gave no measurable speed-up.

Everything a caller reads per step comes from the state rows or from ``sensordata``: positions of
bodies and sites through ``framepos``/``framequat`` sensors, actuator forces through ``actuatorfrc``,
net contact forces through ``contact`` sensors (:func:`add_net_contact_sensor`). The interface is
narrow on purpose (inputs: ctrl, mocap and external wrenches; outputs: state and sensor arrays) so that
a MuJoCo Warp backend can stand behind it.

A world whose state goes bad (NaN, inf or huge qpos/qvel/qacc: MuJoCo resets such a world to
``qpos0``, which rewinds its clock) is flagged in the mask returned by :meth:`MujocoBackend.step`; the
others keep stepping. Callers should reset it to a state of their choosing (the env terminates and
re-initialises that world). Rollout's per-thread data do not keep MuJoCo's warning counters per world,
so a full contact or constraint buffer is only reported by MuJoCo's own warning text (stderr and
``MUJOCO_LOG.TXT``).
"""

from __future__ import annotations

import os

from types import SimpleNamespace

import mujoco
import numpy as np
import torch
from mujoco import rollout

_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
_INPUT_FIELDS = {"ctrl": mujoco.mjtState.mjSTATE_CTRL, "xfrc": mujoco.mjtState.mjSTATE_XFRC_APPLIED,
                 "mocap_pos": mujoco.mjtState.mjSTATE_MOCAP_POS, "mocap_quat": mujoco.mjtState.mjSTATE_MOCAP_QUAT}
_INPUTS = sum(int(b) for b in _INPUT_FIELDS.values())


def add_net_contact_sensor(spec: mujoco.MjSpec, body: str, name: str | None = None):
    """Add a 3-D sensor: the net contact force (world frame) that every other body exerts on ``body``,
    summed over its contacts (MuJoCo's ``<contact body1=... data="force" reduce="netforce"/>``).
    Read it with :func:`net_contact_force`."""
    return spec.add_sensor(name=name or f"netforce_{body}", type=mujoco.mjtSensor.mjSENS_CONTACT,
                           objtype=mujoco.mjtObj.mjOBJ_BODY, objname=body, reftype=mujoco.mjtObj.mjOBJ_UNKNOWN,
                           intprm=[1 << int(mujoco.mjtConDataField.mjCONDATA_FORCE), 3, 1])


def add_frame_pos_sensor(spec: mujoco.MjSpec, frame: str, name: str | None = None):
    """Add a 3-D ``framepos`` sensor: the world position of body ``frame``'s frame (``xpos``) or, when no
    body has that name, of site ``frame`` (``site_xpos``)."""
    objtype = mujoco.mjtObj.mjOBJ_XBODY if spec.body(frame) is not None else mujoco.mjtObj.mjOBJ_SITE
    if objtype == mujoco.mjtObj.mjOBJ_SITE and spec.site(frame) is None:
        raise KeyError(f"add_frame_pos_sensor: no body or site named {frame!r}")
    return spec.add_sensor(name=name or f"pos_{frame}", type=mujoco.mjtSensor.mjSENS_FRAMEPOS, objtype=objtype,
                           objname=frame)


def add_actuator_force_sensor(spec: mujoco.MjSpec, actuator: str, name: str | None = None):
    """Add a 1-D ``actuatorfrc`` sensor: the actuator's force (``actuator_force``)."""
    return spec.add_sensor(name=name or f"frc_{actuator}", type=mujoco.mjtSensor.mjSENS_ACTUATORFRC,
                           objtype=mujoco.mjtObj.mjOBJ_ACTUATOR, objname=actuator)


def sensor_adr(model: mujoco.MjModel, names) -> np.ndarray:
    """``sensordata`` addresses of the named sensors, shaped like ``names`` (a nested list)."""
    return np.vectorize(lambda nm: model.sensor(nm).adr[0], otypes=[int])(np.asarray(names, dtype=object))


def contact_force_index(adr) -> np.ndarray:
    """The ``sensordata`` columns of the 3-D contact sensors at addresses ``adr`` (any shape): ``[*adr.shape, 3]``."""
    return np.asarray(adr)[..., None] + np.arange(3)


def net_contact_force(sensordata, adr=None, index=None):
    """Net contact forces on the bodies of the sensors at addresses ``adr`` (any shape), or at the columns
    ``index`` of :func:`contact_force_index` (precomputed, e.g. as a tensor on the data's device):
    ``[..., *adr.shape, 3]``. MuJoCo reports the force body1 exerts on the others; the sign is flipped to
    give the force on body1."""
    return -sensordata[..., contact_force_index(adr) if index is None else index]


def reset_rows(model: mujoco.MjModel, idx, qpos=None, qvel=None, ctrl=None) -> np.ndarray:
    """The worlds ``idx`` (index array or bool mask) of a reset as indices, its given rows checked: shape
    ``[len(idx), width]`` and finite."""
    idx = np.flatnonzero(idx) if np.asarray(idx).dtype == bool else np.asarray(idx, dtype=int).ravel()
    for name, arr, width in (("qpos", qpos, model.nq), ("qvel", qvel, model.nv), ("ctrl", ctrl, model.nu)):
        if arr is not None:
            arr = np.asarray(arr)
            if arr.shape != (len(idx), width):
                raise ValueError(f"reset: {name} must have shape {(len(idx), width)}, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"reset: {name} contains NaN or inf")
    return idx


def host_data(model: mujoco.MjModel, state, ctrl, xfrc, mocap_pos, mocap_quat) -> mujoco.MjData:
    """A fresh ``MjData`` holding one world's full physics state and inputs, forwarded."""
    d = mujoco.MjData(model)
    mujoco.mj_setState(model, d, state, _FULL)
    d.ctrl[:], d.xfrc_applied[:] = ctrl, xfrc
    if model.nmocap:
        d.mocap_pos[:], d.mocap_quat[:] = mocap_pos, mocap_quat
    mujoco.mj_forward(model, d)
    return d


class HostRows:
    """The worlds' state rows, inputs and ``sensordata`` as host numpy arrays (``state``, ``qpos``,
    ``qvel``, ``sensordata``, ``ctrl``, ``mocap_pos``, ``mocap_quat``, ``xfrc``, ``bad``, ``model``,
    ``_reset_data``), reset and inspected on the host with MuJoCo itself; :attr:`t` holds torch views of
    the same memory (float64, CPU), the interface the env uses on every backend (see
    :class:`~tactiskill.sim.warp_backend.WarpBackend`)."""

    torch_device = torch.device("cpu")

    def _torch_views(self) -> None:
        v = torch.from_numpy
        m = self.model
        self.t = SimpleNamespace(time=v(self.state[:, 0]), qpos=v(self.qpos), qvel=v(self.qvel),
                                 act=v(self.state[:, 1 + m.nq + m.nv:]) if m.na else None, ctrl=v(self.ctrl),
                                 mocap_pos=v(self.mocap_pos), mocap_quat=v(self.mocap_quat), xfrc=v(self.xfrc),
                                 sensordata=v(self.sensordata))

    def step_torch(self) -> torch.Tensor:
        """:meth:`step` with the inputs already written into :attr:`t`; the bad-world mask as a tensor."""
        return torch.from_numpy(self.step())

    def reset_torch(self, idx: torch.Tensor, qpos=None, qvel=None, ctrl=None, mocap_pos=None, mocap_quat=None) -> None:
        """:meth:`reset` with index and row tensors (CPU)."""
        h = lambda x: None if x is None else x.numpy()
        self.reset(idx.numpy(), qpos=h(qpos), qvel=h(qvel), ctrl=h(ctrl), mocap_pos=h(mocap_pos), mocap_quat=h(mocap_quat))

    def _set_inputs(self, ctrl, mocap_pos, mocap_quat) -> None:
        """The step's new inputs (None: keep the last)."""
        if ctrl is not None:
            self.ctrl[:] = ctrl
        if mocap_pos is not None:
            self.mocap_pos[:] = mocap_pos
        if mocap_quat is not None:
            self.mocap_quat[:] = mocap_quat

    def reset(self, idx, qpos: np.ndarray | None = None, qvel: np.ndarray | None = None,
              ctrl: np.ndarray | None = None, mocap_pos: np.ndarray | None = None,
              mocap_quat: np.ndarray | None = None) -> None:
        """Reset the worlds ``idx`` (index array or bool mask) to the given states (rows per world):
        MuJoCo's defaults for what is not given, ``mj_forward`` so that ``sensordata`` matches."""
        idx = reset_rows(self.model, idx, qpos, qvel, ctrl)
        m, d = self.model, self._reset_data
        for r, i in enumerate(idx):
            mujoco.mj_resetData(m, d)
            d.xfrc_applied[:] = self.xfrc[i]
            if qpos is not None:
                d.qpos[:] = qpos[r]
            if qvel is not None:
                d.qvel[:] = qvel[r]
            if ctrl is not None:
                self.ctrl[i] = ctrl[r]
            d.ctrl[:] = self.ctrl[i]
            if mocap_pos is not None:
                self.mocap_pos[i] = mocap_pos[r]
            if mocap_quat is not None:
                self.mocap_quat[i] = mocap_quat[r]
            if m.nmocap:
                d.mocap_pos[:] = self.mocap_pos[i]
                d.mocap_quat[:] = self.mocap_quat[i]
            mujoco.mj_forward(m, d)
            mujoco.mj_getState(m, d, self.state[i], _FULL)
            self.sensordata[i] = d.sensordata
            self.bad[i] = False

    def data(self, i: int) -> mujoco.MjData:
        """A fresh ``MjData`` holding world ``i``'s state and inputs, forwarded (for inspection and
        rendering; editing it does not change the world)."""
        return host_data(self.model, self.state[i], self.ctrl[i], self.xfrc[i], self.mocap_pos[i], self.mocap_quat[i])

    def set_xfrc(self, xfrc: np.ndarray) -> None:
        """Per-world persistent ``xfrc_applied`` [n, nbody, 6] (applied at every substep, kept across resets)."""
        self.xfrc[:] = xfrc



class MujocoBackend(HostRows):
    """Steps ``num_envs`` copies of one ``MjModel``; all arrays are ``[N, ...]`` numpy arrays.

    ``qpos``/``qvel`` are views of the state rows (writing them edits the state); ``ctrl``,
    ``mocap_pos``, ``mocap_quat`` and ``xfrc`` are the inputs applied at every substep."""

    def __init__(self, model: mujoco.MjModel, num_envs: int, substeps: int = 2, num_threads: int | None = None):
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.model = m = model
        self.num_envs = n = int(num_envs)
        self.substeps = int(substeps)
        threads = max(1, min(int(num_threads or os.cpu_count() or 1), n))
        self.num_threads = threads
        self._rollout = rollout.Rollout(nthread=threads if threads > 1 else 0)
        self._scratch = [mujoco.MjData(m) for _ in range(threads)]  # rollout's per-thread data
        self._models = [m] * n
        self._reset_data = mujoco.MjData(m)
        self.nstate = mujoco.mj_stateSize(m, _FULL)
        self.state = np.zeros((n, self.nstate))
        self.qpos = self.state[:, 1:1 + m.nq]  # FULLPHYSICS = [time, qpos, qvel, act, ...]
        self.qvel = self.state[:, 1 + m.nq:1 + m.nq + m.nv]
        self.sensordata = np.zeros((n, m.nsensordata))
        d = self._reset_data
        mujoco.mj_forward(m, d)
        self.ctrl = np.zeros((n, m.nu))
        self.mocap_pos = np.tile(d.mocap_pos, (n, 1, 1))
        self.mocap_quat = np.tile(d.mocap_quat, (n, 1, 1))
        # per-world external body wrenches kept across resets (e.g. parked objects floated against gravity)
        self.xfrc = np.zeros((n, m.nbody, 6))
        self._controls = np.zeros((n, self.substeps, mujoco.mj_stateSize(m, _INPUTS)))
        self._input_slices, a = {}, 0  # a control row holds the _INPUTS fields in mjtState bit order
        for name, bit in sorted(_INPUT_FIELDS.items(), key=lambda kv: int(kv[1])):
            w = mujoco.mj_stateSize(m, bit)
            self._input_slices[name], a = slice(a, a + w), a + w
        self._out_state = np.zeros((n, self.substeps, self.nstate))
        self._out_sens = np.zeros((n, self.substeps, m.nsensordata))
        self.bad = np.zeros(n, dtype=bool)
        self.bad_reason = [""] * n
        self._torch_views()
        self.reset(np.arange(n))

    # -- public API --------------------------------------------------------------------------
    def step(self, ctrl: np.ndarray | None = None, mocap_pos: np.ndarray | None = None,
             mocap_quat: np.ndarray | None = None) -> np.ndarray:
        """Advance every world by ``substeps`` physics steps; returns the bad-world mask ``[N]``."""
        if self._rollout is None:
            raise RuntimeError("MujocoBackend.step after close()")
        m, n = self.model, self.num_envs
        self._set_inputs(ctrl, mocap_pos, mocap_quat)
        c, o = self._controls, self._input_slices
        c[:, :, o["ctrl"]] = self.ctrl[:, None]
        c[:, :, o["xfrc"]] = self.xfrc.reshape(n, 1, -1)
        c[:, :, o["mocap_pos"]] = self.mocap_pos.reshape(n, 1, -1)
        c[:, :, o["mocap_quat"]] = self.mocap_quat.reshape(n, 1, -1)
        t_expect = self.state[:, 0] + self.substeps * m.opt.timestep
        self._rollout.rollout(self._models, self._scratch, self.state, c, control_spec=_INPUTS,
                              skip_checks=True, nstep=self.substeps, initial_warmstart=None,
                              state=self._out_state, sensordata=self._out_sens, chunk_size=None)
        self.state[:] = self._out_state[:, -1]
        self.sensordata[:] = self._out_sens[:, -1]
        # MuJoCo resets a diverged world to qpos0, which rewinds its clock; also catch anything non-finite
        rewound = self.state[:, 0] < t_expect - 0.5 * m.opt.timestep
        finite = np.isfinite(self.state).all(1)
        self.bad[:] = rewound | ~finite
        for i in np.flatnonzero(self.bad):
            self.bad_reason[i] = ("diverged: MuJoCo reset it (NaN, inf or huge qpos/qvel/qacc)" if rewound[i]
                                  else "non-finite state")
        return self.bad.copy()

    def sync_model(self) -> None:
        """Nothing to do: rollout steps the host model itself, edits included (the Warp backend copies)."""

    def close(self) -> None:
        if self._rollout is not None:
            self._rollout.close()
        self._rollout = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

"""Batched MuJoCo physics: N persistent ``MjData`` stepped by a small thread pool.

``mj_step`` releases the GIL, so a pool of ``num_threads`` Python threads (one per core by default)
steps contiguous chunks of worlds in parallel. Persistent data keeps the solver warm start and the full
contact arrays (which ``mujoco.rollout`` drops). The interface is narrow on purpose (inputs: ctrl and
mocap targets; outputs: batched state arrays) so that a MuJoCo Warp backend can stand behind it.

Net contact forces on chosen bodies come from MuJoCo ``contact`` sensors (``reduce="netforce"``, see
:func:`add_net_contact_sensor`), computed inside ``mj_step`` without the GIL, and read from ``sensordata``.

A world whose state goes bad (MuJoCo's bad-qpos/qvel/qacc warnings, raised for NaN, inf or huge
values, or a full contact or constraint buffer) is flagged in the mask returned by :meth:`step`; the others keep
stepping. MuJoCo auto-resets a bad world to its ``qpos0``; callers should reset it to a state of
their choosing (the env terminates and re-initialises that world).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np

_BAD_WARNINGS = np.array([
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_CONTACTFULL,
    mujoco.mjtWarning.mjWARN_CNSTRFULL,
], dtype=int)


class PhysicsError(RuntimeError):
    pass


def add_net_contact_sensor(spec: mujoco.MjSpec, body: str, name: str | None = None):
    """Add a 3-D sensor: the net contact force (world frame) that every other body exerts on ``body``,
    summed over its contacts (MuJoCo's ``<contact body1=... data="force" reduce="netforce"/>``).
    Read it with :func:`net_contact_force`."""
    return spec.add_sensor(name=name or f"netforce_{body}", type=mujoco.mjtSensor.mjSENS_CONTACT,
                           objtype=mujoco.mjtObj.mjOBJ_BODY, objname=body, reftype=mujoco.mjtObj.mjOBJ_UNKNOWN,
                           intprm=[1 << int(mujoco.mjtConDataField.mjCONDATA_FORCE), 3, 1])


def net_contact_force(sensordata, adr):
    """Net contact forces on the bodies of the sensors at addresses ``adr`` (any shape): ``[..., *adr.shape, 3]``.
    MuJoCo reports the force body1 exerts on the others; the sign is flipped to give the force on body1."""
    adr = np.asarray(adr)
    return -sensordata[..., adr[..., None] + np.arange(3)]


class MujocoBackend:
    """Steps ``num_worlds`` copies of one ``MjModel``; all arrays are ``[N, ...]`` numpy views."""

    def __init__(self, model: mujoco.MjModel, num_worlds: int, substeps: int = 2,
                 num_threads: int | None = None):
        if num_worlds < 1:
            raise ValueError(f"num_worlds must be >= 1, got {num_worlds}")
        self.model = model
        self.num_worlds = n = int(num_worlds)
        self.substeps = int(substeps)
        self.datas = [mujoco.MjData(model) for _ in range(n)]
        threads = num_threads or os.cpu_count() or 1
        threads = max(1, min(int(threads), n))
        bounds = np.linspace(0, n, threads + 1).astype(int)
        self._chunks = [range(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
        self._pool = ThreadPoolExecutor(len(self._chunks) - 1) if len(self._chunks) > 1 else None

        m = model
        self.ctrl = np.zeros((n, m.nu))
        self.mocap_pos = np.stack([d.mocap_pos.copy() for d in self.datas])
        self.mocap_quat = np.stack([d.mocap_quat.copy() for d in self.datas])
        self.qpos = np.zeros((n, m.nq))
        self.qvel = np.zeros((n, m.nv))
        self.xpos = np.zeros((n, m.nbody, 3))
        self.xquat = np.zeros((n, m.nbody, 4))
        self.site_xpos = np.zeros((n, m.nsite, 3))
        self.sensordata = np.zeros((n, m.nsensordata))
        self.actuator_force = np.zeros((n, m.nu))
        # per-world external body wrenches kept across resets (e.g. parked objects floated against gravity)
        self.xfrc = np.zeros((n, m.nbody, 6))
        self.bad = np.zeros(n, dtype=bool)
        self.bad_reason = [""] * n
        for i, d in enumerate(self.datas):
            mujoco.mj_forward(m, d)
            self._gather(i, d)

    # -- internals ---------------------------------------------------------------------------
    def _gather(self, i: int, d: mujoco.MjData) -> None:
        self.qpos[i] = d.qpos
        self.qvel[i] = d.qvel
        self.xpos[i] = d.xpos
        self.xquat[i] = d.xquat
        self.site_xpos[i] = d.site_xpos
        self.sensordata[i] = d.sensordata
        self.actuator_force[i] = d.actuator_force

    def _check(self, i: int, d: mujoco.MjData) -> None:
        # MuJoCo's own checks flag NaN, inf and huge values in qpos/qvel/qacc (and auto-reset the
        # world); reading the warning counters costs ~1 us, far less than scanning the state.
        counts = d.warning.number[_BAD_WARNINGS]
        if counts.any():
            self.bad[i] = True
            self.bad_reason[i] = ",".join(mujoco.mjtWarning(w).name for w, c in zip(_BAD_WARNINGS, counts) if c)
            for w in _BAD_WARNINGS:
                d.warning[w].number = 0

    def _step_chunk(self, k: int) -> None:
        m, ns = self.model, self.substeps
        for i in self._chunks[k]:
            d = self.datas[i]
            d.ctrl[:] = self.ctrl[i]
            if m.nmocap:
                d.mocap_pos[:] = self.mocap_pos[i]
                d.mocap_quat[:] = self.mocap_quat[i]
            mujoco.mj_step(m, d, nstep=ns)
            self._check(i, d)
            self._gather(i, d)

    def _run(self, fn) -> None:
        if self._pool is None:
            fn(0)
            return
        futures = [self._pool.submit(fn, k) for k in range(1, len(self._chunks))]
        fn(0)
        for f in futures:
            f.result()

    # -- public API --------------------------------------------------------------------------
    def step(self, ctrl: np.ndarray | None = None, mocap_pos: np.ndarray | None = None,
             mocap_quat: np.ndarray | None = None) -> np.ndarray:
        """Advance every world by ``substeps`` physics steps; returns the bad-world mask ``[N]``."""
        if ctrl is not None:
            self.ctrl[:] = ctrl
        if mocap_pos is not None:
            self.mocap_pos[:] = mocap_pos
        if mocap_quat is not None:
            self.mocap_quat[:] = mocap_quat
        self.bad[:] = False
        self._run(self._step_chunk)
        return self.bad.copy()

    def reset(self, idx, qpos: np.ndarray | None = None, qvel: np.ndarray | None = None,
              ctrl: np.ndarray | None = None, mocap_pos: np.ndarray | None = None,
              mocap_quat: np.ndarray | None = None) -> None:
        """Reset the worlds ``idx`` (index array or bool mask) to the given states (rows per world)."""
        idx = np.flatnonzero(idx) if np.asarray(idx).dtype == bool else np.asarray(idx, dtype=int).ravel()
        m = self.model
        for name, arr, width in (("qpos", qpos, m.nq), ("qvel", qvel, m.nv), ("ctrl", ctrl, m.nu)):
            if arr is not None:
                arr = np.asarray(arr)
                if arr.shape != (len(idx), width):
                    raise ValueError(f"reset: {name} must have shape {(len(idx), width)}, got {arr.shape}")
                if not np.all(np.isfinite(arr)):
                    raise ValueError(f"reset: {name} contains NaN or inf")
        for r, i in enumerate(idx):
            d = self.datas[i]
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
            self.bad[i] = False
            self._gather(i, d)

    def set_xfrc(self, xfrc: np.ndarray) -> None:
        """Per-world persistent ``xfrc_applied`` [n, nbody, 6] (re-applied after every reset)."""
        self.xfrc[:] = xfrc
        for i, d in enumerate(self.datas):
            d.xfrc_applied[:] = xfrc[i]

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

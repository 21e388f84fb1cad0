"""``HandObjectTrackingEnv``: one TorchRL ``EnvBase`` with batch size ``[N]`` over the batched backend.

Each world tracks one processed demonstration of a :class:`~.demos.DemoBank`. Episodes start at a
random frame (reference state initialisation) in training and at frame 0 in evaluation, and end at the
demo's end (``truncated``, a success) or on failure (``terminated``): the kinematic baseline's
thresholds on fingertip, joint-level, object position and rotation errors (tightened by a curriculum),
its missed-contact rule, or a physics blow-up.

Action per hand: 12 finger joint targets in [-1, 1] (mapped linearly onto the joint limits) and a
6-D wrist command in [-1, 1]: a position offset (``wrist_pos_range`` m) and a rotation vector
(``wrist_rot_range`` rad) applied to the reference wrist pose of the next frame, so that a base policy
(e.g. PD replay: fingers = reference, wrist = 0) and a residual add up at the policy level (which also
low-passes the residual, :class:`tactiskill.policies.compose.ResidualLowPass`). The env emits raw leaves
(see :mod:`tactiskill.keys`); observation features are built by transforms.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from .. import keys as K
from ..retarget.kinematics import HAND_BODIES
from ..rewards.composer import RewardComposer
from ..rewards.kernels import RewardContext
from ..sim.geometry import quat_conj, quat_from_rotvec, quat_mul, quat_rotate
from ..sim.physics import MujocoBackend, contact_force_index, net_contact_force
from .config import EnvConfig
from .curricula import apply_curricula, curriculum_scale, physics_scales
from .demos import DemoBank
from .model import assign_objects, build_model, object_table
from .terminations import failures


class HandObjectTrackingEnv(EnvBase):
    def __init__(self, bank: DemoBank, num_envs: int, reward: RewardComposer, cfg: EnvConfig | None = None,
                 seed: int = 0, num_threads: int | None = None):
        cfg = cfg or EnvConfig()
        # the env lives where its physics does: the Warp device for backend=warp, else the host
        dev = torch.device(cfg.warp_device if cfg.backend == "warp" else "cpu")
        super().__init__(batch_size=torch.Size([num_envs]), device=dev)
        self.bank, self.cfg, self.reward = bank.to(dev), cfg, reward.to(dev)
        reward.deferred = cfg.backend == "warp"  # device-resident physics: no host sync for the reward check per step
        self._reward_keys = {t: K.reward_key(t) for t in reward.active_terms}
        self.sides = bank.sides
        self.num_hands = h = len(self.sides)
        self.num_envs = num_envs
        build_model(self)
        if self.cfg.backend == "warp":
            from ..sim.warp_backend import WarpBackend

            self.backend = WarpBackend(self.mj_model, num_envs, self.cfg.substeps, self.cfg.warp_device,
                                       nconmax=self.cfg.warp_nconmax, njmax=self.cfg.warp_njmax)
        elif self.cfg.backend == "mujoco":
            self.backend = MujocoBackend(self.mj_model, num_envs, self.cfg.substeps, num_threads)
        else:
            raise ValueError(f"env.backend: unknown {self.cfg.backend!r}; choose mujoco or warp")
        self.demo_idx = torch.arange(num_envs, device=dev) % bank.num_demos
        self.frame = torch.zeros(num_envs, dtype=torch.long, device=dev)
        self._ref_rows = {}  # offset -> packed reference rows of every world (cleared when frames change)
        self.steps = torch.zeros(num_envs, dtype=torch.long, device=dev)
        self.missed = torch.zeros(num_envs, h, 5, dtype=torch.long, device=dev)
        self._prev_body = None
        self.env_steps = 0
        self.eval_mode = not self.cfg.rsi
        self.start_frame: torch.Tensor | None = None  # [N] evaluation episodes start here instead of frame 0
        assign_objects(self)
        object_table(self)
        self._on_device(dev)
        self._rng = torch.Generator(device=dev).manual_seed(seed)
        self._g0 = self.mj_model.opt.gravity.copy()
        m, obj_bodies = self.mj_model, set(self._obj_body.values())  # the objects' collision geoms
        self._obj_geoms = np.array([g for g in range(m.ngeom) if m.geom_bodyid[g] in obj_bodies
                                    and (m.geom_contype[g] or m.geom_conaffinity[g])], dtype=int)
        self._friction0 = self.mj_model.geom_friction[self._obj_geoms, 0].copy()
        self._physics_scales = None
        lim = self.cfg.finger_force_limit
        self._force_limit = None if lim is None else torch.tensor([float(v) for v in lim], device=dev)
        self._backoff = torch.zeros(num_envs, h, 5, device=dev)  # FORCE_SET's pull-back of each finger (rad)
        self._apply_curricula()
        self._make_specs()

    def _on_device(self, dev: torch.device) -> None:
        """Device mirrors of model.py's numpy index arrays and tables (which stay for host-side tools; its
        tensors are made on the device), so that a step makes no host transfer."""
        long = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.long, device=dev)
        self._ix = SimpleNamespace(free_q=long(self._free_q), free_v=long(self._free_v), finger_q=long(self._finger_q),
                                   finger_v=long(self._finger_v), finger_act=long(self._finger_act), mocap=long(self._mocap),
                                   obj_cols=long(self._obj_cols), w_obj_v=long(self._w_obj_v),
                                   distal=long(contact_force_index(self._distal_force_adr)))
        self._obj_qpos_t = torch.from_numpy(self._obj_qpos_table).to(dev)  # [D, T, cols] float64
        self._qpos0 = torch.from_numpy(self.mj_model.qpos0.copy()).to(dev)
        self._parked_t = torch.from_numpy(self._parked).to(dev)
        self._body_mass = torch.from_numpy(self.mj_model.body_mass.copy()).to(dev)

    # -- specs -------------------------------------------------------------------------------
    def _make_specs(self):
        n, h = self.num_envs, self.num_hands
        dev = self.device
        u = lambda *shape: Unbounded(shape=(n, *shape), dtype=torch.float32, device=dev)
        self.observation_spec = Composite(
            {K.JOINT_POS: u(12 * h), K.JOINT_VEL: u(12 * h), K.WRIST_QUAT: u(4 * h), K.WRIST_LINVEL: u(3 * h),
             K.WRIST_ANGVEL: u(3 * h), K.WRIST_POS: u(3 * h), K.TIP_POS: u(h, 5, 3), K.BODY_POS: u(h, len(HAND_BODIES), 3),
             K.BODY_VEL: u(h, len(HAND_BODIES), 3),
             K.OBJ_POS: u(3 * h), K.OBJ_QUAT: u(4 * h), K.OBJ_LINVEL: u(3 * h), K.OBJ_ANGVEL: u(3 * h),
             K.OBJ_COM: u(3 * h), K.OBJ_WEIGHT: u(h), K.F_SIM: u(5 * h), K.TIP_FORCE: u(h, 5, 3),
             K.DEMO_INDEX: Unbounded(shape=(n,), dtype=torch.int64, device=dev),
             K.FRAME: Unbounded(shape=(n,), dtype=torch.int64, device=dev),
             K.SUCCESS: Unbounded(shape=(n, 1), dtype=torch.bool, device=dev),
             K.FAILURE_CAUSE: Unbounded(shape=(n,), dtype=torch.int64, device=dev)},
            shape=(n,), device=dev)
        b = lambda: Categorical(2, shape=(n, 1), dtype=torch.bool, device=dev)
        self.full_done_spec = Composite({K.DONE: b(), K.TERMINATED: b(), K.TRUNCATED: b()}, shape=(n,), device=dev)
        self.action_spec = Bounded(low=-1.0, high=1.0, shape=(n, 18 * h), dtype=torch.float32, device=dev)
        self.reward_spec = Composite({K.REWARD: u(1), **{K.reward_key(t): u(1) for t in self.reward.active_terms}},
                                     shape=(n,), device=dev)

    # -- reference access ------------------------------------------------------------------
    def ref(self, name: str, offset: int = 0, idx=None):
        """Reference field at frame + offset (clamped to the demo's last frame), [M, H, ...]. For all
        worlds the packed reference row of each offset is gathered once per step and sliced per field."""
        if idx is not None:
            return self.bank.at(name, self.demo_idx[idx], self.frame[idx], offset)
        rows = self._ref_rows.get(offset)
        if rows is None:
            rows = self._ref_rows[offset] = self.bank.rows(self.demo_idx, self.frame, offset)
        return self.bank.field(rows, name)

    def base_action(self) -> torch.Tensor:
        """The PD-replay base command of every world (see :func:`replay_command`)."""
        return replay_command(self.ref("q", 1), self.q_lower, self.q_upper)

    # -- TorchRL API -------------------------------------------------------------------------
    def close(self, *, raise_if_closed: bool = True):
        self.backend.close()
        super().close(raise_if_closed=raise_if_closed)

    def _set_seed(self, seed):
        self._rng.manual_seed(int(seed) if seed is not None else 0)

    def _reset(self, tensordict=None, **kwargs):
        n, dev = self.num_envs, self.device
        mask = torch.ones(n, dtype=torch.bool, device=dev)
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(n)
        idx = torch.nonzero(mask).flatten()
        if len(idx):
            self._reset_worlds(idx)
        obs = self._observe(reset=idx)
        no = torch.zeros(n, 1, dtype=torch.bool, device=dev)
        obs.update({K.SUCCESS: no, K.FAILURE_CAUSE: torch.zeros(n, dtype=torch.long, device=dev), K.DONE: no.clone(),
                    K.TERMINATED: no.clone(), K.TRUNCATED: no.clone()})
        return TensorDict(obs, batch_size=[n], device=dev)

    def _reset_worlds(self, idx: torch.Tensor):
        b, m, dev, ix = self.bank, self.mj_model, self.device, self._ix
        length = b.length[self.demo_idx[idx]]
        if not self.eval_mode:
            hi = (length.float() * self.cfg.rsi_max_fraction).clamp(min=1).long()
            start = (torch.rand(len(idx), generator=self._rng, device=dev) * hi.float()).long()
        else:  # frame 0, or the frames a caller asked for (benchmarks, tests)
            start = (torch.zeros(len(idx), dtype=torch.long, device=dev) if self.start_frame is None
                     else self.start_frame.to(dev)[idx])
        self.frame[idx] = start
        self._ref_rows.clear()
        self.steps[idx] = 0
        self.missed[idx] = 0
        self._backoff[idx] = 0.0
        k, f64 = len(idx), torch.float64  # the rows are built in double precision, as MuJoCo's state
        qpos = self._reference_qpos(idx)
        qvel = torch.zeros(k, m.nv, dtype=f64, device=dev)
        ctrl = torch.zeros(k, m.nu, dtype=f64, device=dev)
        mpos = self.backend.t.mocap_pos[idx].to(f64, copy=True)
        mquat = self.backend.t.mocap_quat[idx].to(f64, copy=True)
        wp, wq = self.ref("wrist_pos", 0, idx).double(), self.ref("wrist_quat", 0, idx).double()
        wv, ww = self.ref("wrist_linvel", 0, idx).double(), self.ref("wrist_angvel", 0, idx).double()
        q, dq = self.ref("q", 0, idx).double(), self.ref("dq", 0, idx).double()
        for hi in range(self.num_hands):  # the free joint's angular velocity is in the body frame
            qvel[:, ix.free_v[hi]] = torch.cat([wv[:, hi], quat_rotate(quat_conj(wq[:, hi]), ww[:, hi])], 1)
            qvel[:, ix.finger_v[hi]] = dq[:, hi]
            ctrl[:, ix.finger_act[hi]] = q[:, hi]
            mpos[:, ix.mocap[hi]] = wp[:, hi]
            mquat[:, ix.mocap[hi]] = wq[:, hi]
        ov = self.ref("obj_linvel", 0, idx).double()  # object velocity of each hand's object
        rows = torch.arange(k, device=dev)[:, None]
        for hi in range(self.num_hands if not self.cfg.hand_only else 0):
            qvel[rows, ix.w_obj_v[idx, hi, :3]] = ov[:, hi]
        self.backend.reset_torch(idx, qpos=qpos, qvel=qvel, ctrl=ctrl, mocap_pos=mpos, mocap_quat=mquat)

    def reference_qpos(self, idx: torch.Tensor | None = None) -> np.ndarray:
        """qpos of the reference at each world's current frame (numpy, for renders and tools): hands on the
        retargeted wrist pose and joints, objects on their demo trajectories (or parked)."""
        idx = None if idx is None else torch.as_tensor(idx, device=self.device)
        return self._reference_qpos(idx).cpu().numpy()

    def _reference_qpos(self, idx: torch.Tensor | None = None) -> torch.Tensor:
        """:meth:`reference_qpos` as a float64 tensor on the env's device (the resets' rows)."""
        idx = torch.arange(self.num_envs, device=self.device) if idx is None else idx
        ix = self._ix
        qpos = self._qpos0.repeat(len(idx), 1)
        wp, wq = self.ref("wrist_pos", 0, idx).double(), self.ref("wrist_quat", 0, idx).double()
        q = self.ref("q", 0, idx).double()
        for hi in range(self.num_hands):
            qpos[:, ix.free_q[hi]] = torch.cat([wp[:, hi], wq[:, hi]], 1)
            qpos[:, ix.finger_q[hi]] = q[:, hi]
        frame = torch.minimum(self.frame[idx], self.bank.length[self.demo_idx[idx]] - 1)
        qpos[:, ix.obj_cols] = self._obj_qpos_t[self.demo_idx[idx], frame]
        return qpos

    def _step(self, tensordict):
        cfg, n, h = self.cfg, self.num_envs, self.num_hands
        a = tensordict.get(K.ACTION).clamp(-1.0, 1.0).reshape(n, h, 18)
        q_target = self.q_lower + 0.5 * (a[..., :12] + 1.0) * (self.q_upper - self.q_lower)
        ref_p, ref_q = self.ref("wrist_pos", 1), self.ref("wrist_quat", 1)
        tgt_p = ref_p + cfg.wrist_pos_range * a[..., 12:15]
        if cfg.wrist_lead:  # the lead rotation (reference angular velocity) composes on the left
            tgt_p = tgt_p + self._lead[0] * self.ref("wrist_linvel", 1)
            rv = torch.stack([cfg.wrist_rot_range * a[..., 15:18], self._lead[1] * self.ref("wrist_angvel", 1)])
            dq = quat_from_rotvec(rv)
            tgt_q = quat_mul(quat_mul(dq[1], dq[0]), ref_q)
        else:
            tgt_q = quat_mul(quat_from_rotvec(cfg.wrist_rot_range * a[..., 15:18]), ref_q)
        t, ix = self.backend.t, self._ix  # the inputs are written in place; the wrist servos' ctrl stays 0 (they track mocap)
        if cfg.finger_force_limit is not None:
            q_target = self._force_set(q_target)
        t.ctrl[:, ix.finger_act] = q_target.to(t.ctrl.dtype)
        t.mocap_pos[:, ix.mocap] = tgt_p.to(t.mocap_pos.dtype)
        t.mocap_quat[:, ix.mocap] = tgt_q.to(t.mocap_quat.dtype)
        self._apply_curricula()
        bad = self.backend.step_torch()
        self.frame += 1
        self._ref_rows.clear()
        self.steps += 1
        self.env_steps += 1
        obs = self._observe()
        ctx = self._reward_context(obs)
        reward, terms = self.reward(ctx)
        cause = failures(self, obs, ctx, bad)
        terminated = (cause > 0).unsqueeze(-1)
        truncated = (self.frame >= self._last_frame).unsqueeze(-1) & ~terminated
        obs[K.REWARD] = reward.unsqueeze(-1)
        for name, val in terms.items():
            obs[self._reward_keys[name]] = val.unsqueeze(-1)
        obs.update({K.SUCCESS: truncated, K.FAILURE_CAUSE: cause, K.TERMINATED: terminated, K.TRUNCATED: truncated,
                    K.DONE: terminated | truncated})
        return TensorDict(obs, batch_size=[n], device=self.device)

    def _force_set(self, q_target: torch.Tensor) -> torch.Tensor:
        """The real hand's FORCE_SET (``env.finger_force_limit``): each finger's flexion targets are pulled
        back by b_i, which grows by ``force_set_gain`` rad per N its measured force F_i (the touch pads of
        the last step) exceeds its limit and shrinks back to 0 below it,

            b_i <- clip(b_i + gain * (F_i - limit_i), 0, FORCE_SET_MAX),

        so a command that would press harder stops the finger at its limit, and a weaker one is untouched.
        The cap keeps b from winding up where an external load holds F above the limit whatever the finger
        does (unbounded, b reached 3 rad and the physics blew up). b restarts at 0 with every episode."""
        n, h = self.num_envs, self.num_hands
        f = self._sens[:, self._i_pads].sum(-1).reshape(n, h, 5)
        self._backoff = (self._backoff + self.cfg.force_set_gain * (f - self._force_limit)).clamp(0.0, FORCE_SET_MAX)
        return q_target - self._backoff[..., self.joint_finger] * self.flex_mask

    # -- observation and reward context -----------------------------------------------------
    def _observe(self, reset: torch.Tensor | None = None) -> dict:
        """The raw observation leaves of every world (a dict; the step adds reward and done keys)."""
        t, n = self.backend.t, self.num_envs
        f32 = lambda a: a.to(torch.float32, copy=True)  # a copy: the backend's arrays change with the next step
        qpos, qvel, sens = f32(t.qpos), f32(t.qvel), f32(t.sensordata)
        self._sens = sens  # float32 sensordata of this step, also read by _reward_context
        wq, wv = qpos[:, self._i_wq], qvel[:, self._i_wv]  # [n, h, 4], [n, h, 3]
        ww = quat_rotate(wq, qvel[:, self._i_ww])  # the free joint's angular velocity is in the body frame
        body = sens[:, self._i_points]  # [n, h, 17, 3]
        if self._prev_body is None or reset is not None:
            prev = body.clone() if self._prev_body is None else self._prev_body.clone()
            if reset is not None:
                prev[reset] = body[reset]
            self._prev_body = prev
        body_vel = (body - self._prev_body) * (1.0 / (self.mj_model.opt.timestep * self.cfg.substeps))
        self._prev_body = body
        obj_qpos = qpos[self._rows[..., None], self._i_obj_q]  # [n, h, 7]: a free body's frame is its qpos
        obj_pos, obj_quat = obj_qpos[..., :3], obj_qpos[..., 3:]
        vq = qvel[self._rows[..., None], self._i_obj_v]  # [n, h, 6]
        obj_w = quat_rotate(obj_quat, vq[..., 3:])
        obj_com = obj_pos + quat_rotate(obj_quat, self._w_obj_ipos)
        f_sim = sens[:, self._i_pads].sum(-1)  # [n, h, 5]
        tip_force = net_contact_force(sens, index=self._ix.distal)  # [n, h, 5, 3]
        return {
            K.JOINT_POS: qpos[:, self._i_fq], K.JOINT_VEL: qvel[:, self._i_fv],
            K.WRIST_QUAT: wq.reshape(n, -1), K.WRIST_LINVEL: wv.reshape(n, -1), K.WRIST_ANGVEL: ww.reshape(n, -1),
            K.WRIST_POS: qpos[:, self._i_wp].reshape(n, -1), K.TIP_POS: sens[:, self._i_tips],
            K.BODY_POS: body, K.BODY_VEL: body_vel,
            K.OBJ_POS: obj_pos.reshape(n, -1), K.OBJ_QUAT: obj_quat.reshape(n, -1),
            K.OBJ_LINVEL: vq[..., :3].reshape(n, -1), K.OBJ_ANGVEL: obj_w.reshape(n, -1),
            K.OBJ_COM: obj_com.reshape(n, -1), K.OBJ_WEIGHT: self._w_obj_mass.clone(),
            K.F_SIM: f_sim.reshape(n, -1), K.TIP_FORCE: tip_force,
            K.DEMO_INDEX: self.demo_idx.clone(), K.FRAME: self.frame.clone(),
        }

    # -- curricula (see curricula.py) -------------------------------------------------------
    def physics_scales(self) -> tuple[float, float]:
        return physics_scales(self)

    def _apply_curricula(self) -> None:
        apply_curricula(self)

    def curriculum_scale(self) -> float:
        return curriculum_scale(self)

    def _reward_context(self, td) -> RewardContext:
        n, h = self.num_envs, self.num_hands
        tau, wrench = self._sens[:, self._i_tau], self._sens[:, self._i_wrench]  # [n, h, 12], [n, h, 6]
        return RewardContext({
            "tip_pos": td[K.TIP_POS], "ref_tip_pos": self.ref("tips"),
            "body_pos": td[K.BODY_POS], "ref_body_pos": self.ref("bodies"),
            "body_vel": td[K.BODY_VEL], "ref_body_vel": self.ref("body_vel"),
            "wrist_pos": td[K.WRIST_POS].reshape(n, h, 3), "ref_wrist_pos": self.ref("wrist_pos"),
            "wrist_quat": td[K.WRIST_QUAT].reshape(n, h, 4), "ref_wrist_quat": self.ref("wrist_quat"),
            "wrist_linvel": td[K.WRIST_LINVEL].reshape(n, h, 3), "ref_wrist_linvel": self.ref("wrist_linvel"),
            "wrist_angvel": td[K.WRIST_ANGVEL].reshape(n, h, 3), "ref_wrist_angvel": self.ref("wrist_angvel"),
            "joint_vel": td[K.JOINT_VEL].reshape(n, h, 12), "joint_torque": tau, "wrist_wrench": wrench,
            "obj_pos": td[K.OBJ_POS].reshape(n, h, 3), "ref_obj_pos": self.ref("obj_pos"),
            "obj_quat": td[K.OBJ_QUAT].reshape(n, h, 4), "ref_obj_quat": self.ref("obj_quat"),
            "obj_linvel": td[K.OBJ_LINVEL].reshape(n, h, 3), "ref_obj_linvel": self.ref("obj_linvel"),
            "obj_angvel": td[K.OBJ_ANGVEL].reshape(n, h, 3), "ref_obj_angvel": self.ref("obj_angvel"),
            "f_sim": td[K.F_SIM].reshape(n, h, 5), "f_human": self.ref("f_human"),
            "tip_force": td[K.TIP_FORCE], "ref_tip_distance": self.ref("tip_distance"),
        })


FORCE_SET_MAX = 0.5  # rad, the most FORCE_SET opens a finger from its command (HandObjectTrackingEnv._force_set)


def replay_command(q_next, q_lower, q_upper) -> torch.Tensor:
    """PD replay: finger targets = the reference joints of the next frame (normalised to [-1, 1] over
    the joint limits), wrist offset 0. q_next [..., H, 12] -> [..., 18 H]."""
    a = (2.0 * (q_next - q_lower) / (q_upper - q_lower) - 1.0).clamp(-1, 1)
    out = torch.cat([a, a.new_zeros(*a.shape[:-1], 6)], -1)
    return out.flatten(-2)

"""``HandObjectTrackingEnv``: one TorchRL ``EnvBase`` with batch size ``[N]`` over the batched backend.

Each world tracks one processed demonstration of a :class:`~.demos.DemoBank`. Episodes start at a
random frame (reference state initialisation) in training and at frame 0 in evaluation, and end at the
demo's end (``truncated``, a success) or on failure (``terminated``): the kinematic baseline's
thresholds on fingertip, joint-level, object position and rotation errors (tightened by a curriculum),
its missed-contact rule, or a physics blow-up.

Action per hand: 12 finger joint targets in [-1, 1] (mapped linearly onto the joint limits) and a
6-D wrist command in [-1, 1]: a position offset (``wrist_pos_range`` m) and a rotation vector
(``wrist_rot_range`` rad) applied to the reference wrist pose of the next frame, so that a base policy
(e.g. PD replay: fingers = reference, wrist = 0) and a residual add up at the policy level. When the
step's input also carries the policy's ``base_action``, the residual (action - base_action) is low-passed
first (``residual_smoothing``). The env emits raw leaves (see :mod:`tactiskill.keys`); observation
features are built by transforms.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from .. import keys as K
from ..rewards.composer import RewardComposer
from ..rewards.kernels import RewardContext, error, level_error
from .demos import TRACKED_FRAMES, DemoBank
from .inspire import FINGERS
from .objects import ObjectSpec
from .physics import (MujocoBackend, add_actuator_force_sensor, add_frame_pos_sensor, add_net_contact_sensor,
                      net_contact_force, sensor_adr)
from .scene import HAND_PREFIX, SceneConfig, WristServo, build_scene

FINGER_PADS = {f: (f"{f}_tip", f"{f}_middle", f"{f}_proximal") for f in FINGERS}
DISTAL = {"thumb": "thumb_distal", **{f: f"{f}_intermediate" for f in FINGERS[1:]}}
TIP_THRESH = (0.04, 0.045, 0.05, 0.06, 0.06)  # thumb, index, middle, ring, pinky (m, at s = 0.7)
FAILURE_CAUSES = ("none", "tip", "joints", "object_pos", "object_rot", "missed_contact", "physics")


@dataclass
class EnvConfig:
    substeps: int = 2
    rsi: bool = True  # random start frame (training); False: frame 0 (evaluation)
    rsi_max_fraction: float = 0.98
    grace_steps: int = 8
    tip_threshold: tuple = TIP_THRESH
    level1_threshold: float = 0.07
    level2_threshold: float = 0.08
    obj_pos_threshold: float = 0.02
    obj_rot_threshold_deg: float = 30.0
    terminate_on_hand: bool = True
    terminate_on_object: bool = True
    missed_contact: bool = True
    missed_contact_distance: float = 0.005
    missed_contact_steps: int = 3
    curriculum_start: float = 1.0
    curriculum_end: float = 0.7
    curriculum_steps: float = 3200.0  # env steps (per world) of exponential tightening
    wrist_pos_range: float = 0.04
    wrist_rot_range: float = 0.3
    wrist_lead: bool = True  # feed the reference velocity forward through the servo lag
    # low-pass on the residual part of the command, r_t = a * r_{t-1} + (1 - a) * (action - base_action)
    # (a in [0, 1); 0: off). Needs the policy's ``base_action`` in the step's input (a step without it
    # is not smoothed); the filter restarts at each world's reset. 0 here is what configs from before the
    # option get; conf/env/default.yaml sets 0.3
    residual_smoothing: float = 0.0
    replay_grip: float = 0.0  # rad/N of extra flexion in the replay base command (see base_action)
    contact_threshold: float = 0.3
    finger_segments: tuple = ("tip", "middle", "proximal")
    garage: tuple = (3.0, 0.0, 0.0)
    max_linvel: float = 20.0  # m/s; faster wrists or objects end the episode as a physics failure
    max_angvel: float = 200.0  # rad/s
    hand_only: bool = False  # stage 1: every object stays parked; hand tracking only
    gravity_curriculum_steps: float = 1920.0  # env steps of gravity 0 -> 1 in training (0: full gravity)
    friction_scale_start: float = 3.0  # object friction x this at the start of training, -> 1 ...
    friction_curriculum_steps: float = 1920.0  # ... linearly over these env steps (0: no relaxation)
    object_friction: float = 1.0  # sliding friction of the objects (MuJoCo takes the max of the pair)
    wrist: WristServo = field(default_factory=WristServo)


_CONJ = torch.tensor([1.0, -1.0, -1.0, -1.0])


def _hamilton_table() -> torch.Tensor:
    """[4, 16] table T with (a ⊗ b)_i = Σ_k (a @ T)[4 i + k] b_k (the Hamilton product, w first)."""
    t = torch.zeros(4, 4, 4)  # [j (a), i (out), k (b)]
    for i, terms in enumerate((((0, 0, 1), (1, 1, -1), (2, 2, -1), (3, 3, -1)),
                               ((0, 1, 1), (1, 0, 1), (2, 3, 1), (3, 2, -1)),
                               ((0, 2, 1), (1, 3, -1), (2, 0, 1), (3, 1, 1)),
                               ((0, 3, 1), (1, 2, 1), (2, 1, -1), (3, 0, 1)))):
        for j, k, sign in terms:
            t[j, i, k] = sign
    return t.reshape(4, 16)


_HAMILTON = _hamilton_table()


def _quat_conj(q):
    return q * _CONJ.to(q.dtype)


def _quat_mul(a, b):
    """Hamilton product a ⊗ b (w, x, y, z), as two small matmuls (a few ops instead of ~25)."""
    left = (a @ _HAMILTON.to(a.dtype)).unflatten(-1, (4, 4))  # the left-multiplication matrix of a
    return (left @ b.unsqueeze(-1)).squeeze(-1)


def quat_from_rotvec(v):
    """Unit quaternion of rotation vector v: (cos θ/2, v sin(θ/2)/θ), with sin(θ/2)/θ = sinc(θ/2π)/2."""
    theta = torch.linalg.norm(v, dim=-1, keepdim=True)
    return torch.cat([torch.cos(0.5 * theta), v * (0.5 * torch.sinc(theta * (0.5 / np.pi)))], -1)


class HandObjectTrackingEnv(EnvBase):
    def __init__(self, bank: DemoBank, num_envs: int, reward: RewardComposer, cfg: EnvConfig | None = None,
                 seed: int = 0, num_threads: int | None = None):
        super().__init__(batch_size=torch.Size([num_envs]), device="cpu")
        self.bank, self.cfg, self.reward = bank, cfg or EnvConfig(), reward
        if not 0.0 <= self.cfg.residual_smoothing < 1.0:
            raise ValueError(f"env.residual_smoothing must be in [0, 1) (0: off), got {self.cfg.residual_smoothing}")
        self._reward_keys = {t: K.reward_key(t) for t in reward.active_terms}
        self.sides = bank.sides
        self.num_hands = h = len(self.sides)
        self.num_worlds = num_envs
        self._build_model()
        self.backend = MujocoBackend(self.mj_model, num_envs, self.cfg.substeps, num_threads)
        self.demo_idx = torch.arange(num_envs) % bank.num_demos
        self.frame = torch.zeros(num_envs, dtype=torch.long)
        self._ref_rows = {}  # offset -> packed reference rows of every world (cleared when frames change)
        self.steps = torch.zeros(num_envs, dtype=torch.long)
        self.missed = torch.zeros(num_envs, h, 5, dtype=torch.long)
        self._residual = torch.zeros(num_envs, 18 * h)  # the smoothed residual last applied
        self._prev_body = None
        self.env_steps = 0
        self.eval_mode = not self.cfg.rsi
        self._assign_objects()
        self._object_table()
        self._rng = torch.Generator().manual_seed(seed)
        self._g0 = self.mj_model.opt.gravity.copy()
        m, obj_bodies = self.mj_model, set(self._obj_body.values())  # the objects' collision geoms
        self._obj_geoms = np.array([g for g in range(m.ngeom) if m.geom_bodyid[g] in obj_bodies
                                    and (m.geom_contype[g] or m.geom_conaffinity[g])], dtype=int)
        self._friction0 = self.mj_model.geom_friction[self._obj_geoms, 0].copy()
        self._physics_scales = None
        self._apply_curricula()
        self._make_specs()

    # -- model -------------------------------------------------------------------------------
    def _build_model(self):
        cfg, bank = self.cfg, self.bank
        objs = [ObjectSpec(n, bank.obj_mesh[n], mass=bank.obj_mass[n], pos=self._garage(k), friction=cfg.object_friction)
                for k, n in enumerate(bank.all_objects)]
        spec = build_scene(SceneConfig(hands=self.sides, actuation="independent", objects=objs, wrist=cfg.wrist))
        # what the env reads each step besides qpos/qvel comes from sensors (see physics.py): tracked
        # frame and fingertip positions, finger and wrist actuator forces, net contact force per distal link
        for s in self.sides:
            p = HAND_PREFIX[s]
            for name in dict.fromkeys([*TRACKED_FRAMES, *(f"{f}_tip" for f in FINGERS)]):
                add_frame_pos_sensor(spec, p + name)
            for a in spec.actuators:
                if a.name.startswith(p):
                    add_actuator_force_sensor(spec, a.name)
            for finger in FINGERS:
                add_net_contact_sensor(spec, p + DISTAL[finger])
        m = self.mj_model = spec.compile()
        self.joint_names = [m.joint(i).name for i in range(m.njnt)]
        jn = [n for n in self.joint_names if n.startswith(HAND_PREFIX[self.sides[0]]) and "wrist" not in n]
        self.finger_joints = [n[len(HAND_PREFIX[self.sides[0]]):] for n in jn]
        H = self.num_hands
        self._free_q = np.zeros((H, 7), int)
        self._free_v = np.zeros((H, 6), int)
        self._finger_q = np.zeros((H, 12), int)
        self._finger_v = np.zeros((H, 12), int)
        self._finger_act = np.zeros((H, 12), int)
        self._wrist_act = np.zeros((H, 6), int)
        self._mocap = np.zeros(H, int)
        self._base = np.zeros(H, int)
        self._distal_force_adr = np.zeros((H, 5), int)
        self._pad_adr = np.zeros((H, 5, len(cfg.finger_segments)), int)
        for hi, s in enumerate(self.sides):
            p = HAND_PREFIX[s]
            fj = m.joint(f"{p}wrist_free")
            self._free_q[hi] = fj.qposadr[0] + np.arange(7)
            self._free_v[hi] = fj.dofadr[0] + np.arange(6)
            for j, name in enumerate(self.finger_joints):
                jj = m.joint(p + name)
                self._finger_q[hi, j], self._finger_v[hi, j] = jj.qposadr[0], jj.dofadr[0]
                self._finger_act[hi, j] = m.actuator(f"{p}act_{name}").id
            for k, ax in enumerate(("x", "y", "z", "rx", "ry", "rz")):
                self._wrist_act[hi, k] = m.actuator(f"{p}wrist_{ax}").id
            self._mocap[hi] = m.body(f"{p}wrist_target").mocapid[0]
            self._base[hi] = m.body(f"{p}base").id
            for f, finger in enumerate(FINGERS):
                self._distal_force_adr[hi, f] = m.sensor(f"netforce_{p}{DISTAL[finger]}").adr[0]
                for g, seg in enumerate(cfg.finger_segments):
                    self._pad_adr[hi, f, g] = m.sensor(f"{p}touch_{finger}_{seg}").adr[0]
        # index tensors into the per-step arrays (hands along dim 0)
        t = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.long)
        pre = [HAND_PREFIX[s] for s in self.sides]
        xyz = np.arange(3)
        self._i_points = t(sensor_adr(m, [[f"pos_{p}{f}" for f in TRACKED_FRAMES] for p in pre])[..., None] + xyz)
        self._i_tips = t(sensor_adr(m, [[f"pos_{p}{f}_tip" for f in FINGERS] for p in pre])[..., None] + xyz)
        self._i_tau = t(sensor_adr(m, [[f"frc_{m.actuator(a).name}" for a in row] for row in self._finger_act]))
        self._i_wrench = t(sensor_adr(m, [[f"frc_{m.actuator(a).name}" for a in row] for row in self._wrist_act]))
        self._i_wp, self._i_wq = t(self._free_q[:, :3]), t(self._free_q[:, 3:])  # [H, 3], [H, 4]
        self._i_wv, self._i_ww = t(self._free_v[:, :3]), t(self._free_v[:, 3:])
        self._i_fq, self._i_fv = t(self._finger_q.reshape(-1)), t(self._finger_v.reshape(-1))  # [12 H]
        self._i_pads = t(self._pad_adr)  # [H, 5, segments] touch-sensor addresses
        self._obj_q = {n: m.joint(f"{n}_free").qposadr[0] + np.arange(7) for n in self.bank.all_objects}
        self._obj_v = {n: m.joint(f"{n}_free").dofadr[0] + np.arange(6) for n in self.bank.all_objects}
        self._obj_body = {n: m.body(n).id for n in self.bank.all_objects}
        lo = np.array([m.joint(f"{HAND_PREFIX[self.sides[0]]}{n}").range[0] for n in self.finger_joints])
        hi_ = np.array([m.joint(f"{HAND_PREFIX[self.sides[0]]}{n}").range[1] for n in self.finger_joints])
        self.q_lower, self.q_upper = torch.tensor(lo, dtype=torch.float32), torch.tensor(hi_, dtype=torch.float32)
        self._tip_threshold = torch.tensor(cfg.tip_threshold, dtype=torch.float32)
        self._lead = (cfg.wrist.kv_pos / cfg.wrist.kp_pos, cfg.wrist.kv_rot / cfg.wrist.kp_rot)
        # which finger each of the 12 joints belongs to, and which joints flex (all but the thumb yaw)
        self.joint_finger = torch.tensor([FINGERS.index(n.split("_")[0]) for n in self.finger_joints])
        self.flex_mask = torch.tensor([0.0 if "yaw" in n else 1.0 for n in self.finger_joints])

    def _garage(self, k):
        """Parking spot of object k: far from the hands and from each other, in the air. A parked object
        floats (an external force cancels its weight, see ``_assign_objects``), so it makes no contacts
        and costs the solver nothing."""
        g = self.cfg.garage
        return (g[0] + 0.6 * k, g[1], g[2] + 1.0)

    # -- specs -------------------------------------------------------------------------------
    def _make_specs(self):
        n, h = self.num_worlds, self.num_hands
        u = lambda *shape: Unbounded(shape=(n, *shape), dtype=torch.float32)
        self.observation_spec = Composite(
            {K.JOINT_POS: u(12 * h), K.JOINT_VEL: u(12 * h), K.WRIST_QUAT: u(4 * h), K.WRIST_LINVEL: u(3 * h),
             K.WRIST_ANGVEL: u(3 * h), K.WRIST_POS: u(3 * h), K.TIP_POS: u(h, 5, 3), K.BODY_POS: u(h, len(TRACKED_FRAMES), 3),
             K.BODY_VEL: u(h, len(TRACKED_FRAMES), 3),
             K.OBJ_POS: u(3 * h), K.OBJ_QUAT: u(4 * h), K.OBJ_LINVEL: u(3 * h), K.OBJ_ANGVEL: u(3 * h),
             K.OBJ_COM: u(3 * h), K.OBJ_WEIGHT: u(h), K.F_SIM: u(5 * h), K.TIP_FORCE: u(h, 5, 3),
             K.DEMO_INDEX: Unbounded(shape=(n,), dtype=torch.int64), K.FRAME: Unbounded(shape=(n,), dtype=torch.int64),
             K.SUCCESS: Unbounded(shape=(n, 1), dtype=torch.bool),
             K.FAILURE_CAUSE: Unbounded(shape=(n,), dtype=torch.int64)},
            shape=(n,))
        b = lambda: Categorical(2, shape=(n, 1), dtype=torch.bool)
        self.full_done_spec = Composite({K.DONE: b(), K.TERMINATED: b(), K.TRUNCATED: b()}, shape=(n,))
        self.action_spec = Bounded(low=-1.0, high=1.0, shape=(n, 18 * h), dtype=torch.float32)
        self.reward_spec = Composite({K.REWARD: u(1), **{K.reward_key(t): u(1) for t in self.reward.active_terms}},
                                     shape=(n,))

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

    def base_action(self, grip: float | None = None) -> torch.Tensor:
        """The PD-replay base command of every world (see :func:`replay_command`)."""
        grip = self.cfg.replay_grip if grip is None else grip
        return replay_command(self.ref("q", 1), self.ref("f_human", 1), self.q_lower, self.q_upper, grip,
                              self.joint_finger, self.flex_mask)

    # -- TorchRL API -------------------------------------------------------------------------
    def close(self, *, raise_if_closed: bool = True):
        self.backend.close()
        super().close(raise_if_closed=raise_if_closed)

    def _set_seed(self, seed):
        self._rng.manual_seed(int(seed) if seed is not None else 0)

    def _reset(self, tensordict=None, **kwargs):
        n = self.num_worlds
        mask = torch.ones(n, dtype=torch.bool)
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(n)
        idx = torch.nonzero(mask).flatten()
        if len(idx):
            self._reset_worlds(idx)
        obs = self._observe(reset=idx)
        no = torch.zeros(n, 1, dtype=torch.bool)
        obs.update({K.SUCCESS: no, K.FAILURE_CAUSE: torch.zeros(n, dtype=torch.long), K.DONE: no.clone(),
                    K.TERMINATED: no.clone(), K.TRUNCATED: no.clone()})
        return TensorDict(obs, batch_size=[n])

    def _reset_worlds(self, idx: torch.Tensor):
        b, m = self.bank, self.mj_model
        length = b.length[self.demo_idx[idx]]
        if not self.eval_mode:
            hi = (length.float() * self.cfg.rsi_max_fraction).clamp(min=1).long()
            start = (torch.rand(len(idx), generator=self._rng) * hi.float()).long()
        else:
            start = torch.zeros(len(idx), dtype=torch.long)
        self.frame[idx] = start
        self._ref_rows.clear()
        self.steps[idx] = 0
        self.missed[idx] = 0
        self._residual[idx] = 0.0
        qpos = self.reference_qpos(idx)
        qvel = np.zeros((len(idx), m.nv))
        ctrl = np.zeros((len(idx), m.nu))
        mpos = self.backend.mocap_pos[idx.numpy()].copy()
        mquat = self.backend.mocap_quat[idx.numpy()].copy()
        wp, wq = self.ref("wrist_pos", 0, idx).numpy(), self.ref("wrist_quat", 0, idx).numpy()
        wv, ww = self.ref("wrist_linvel", 0, idx).numpy(), self.ref("wrist_angvel", 0, idx).numpy()
        q, dq = self.ref("q", 0, idx).numpy(), self.ref("dq", 0, idx).numpy()
        for hi in range(self.num_hands):
            qvel[:, self._free_v[hi]] = np.concatenate([wv[:, hi], _world_to_body(wq[:, hi], ww[:, hi])], 1)
            qvel[:, self._finger_v[hi]] = dq[:, hi]
            ctrl[:, self._finger_act[hi]] = q[:, hi]
            mpos[:, self._mocap[hi]] = wp[:, hi]
            mquat[:, self._mocap[hi]] = wq[:, hi]
        ov = self.ref("obj_linvel", 0, idx).numpy()  # object velocity of each hand's object
        for hi in range(self.num_hands if not self.cfg.hand_only else 0):
            qvel[np.arange(len(idx)), self._w_obj_v[idx.numpy(), hi, :3].T] = ov[:, hi].T
        self.backend.reset(idx.numpy(), qpos=qpos, qvel=qvel, ctrl=ctrl, mocap_pos=mpos, mocap_quat=mquat)

    def reference_qpos(self, idx: torch.Tensor | None = None) -> np.ndarray:
        """qpos of the reference at each world's current frame: hands on the retargeted wrist pose and
        joints, objects on their demo trajectories (or parked). Used for resets and reference renders."""
        idx = torch.arange(self.num_worlds) if idx is None else idx
        qpos = np.tile(self.mj_model.qpos0, (len(idx), 1))
        wp, wq = self.ref("wrist_pos", 0, idx).numpy(), self.ref("wrist_quat", 0, idx).numpy()
        q = self.ref("q", 0, idx).numpy()
        for hi in range(self.num_hands):
            qpos[:, self._free_q[hi]] = np.concatenate([wp[:, hi], wq[:, hi]], 1)
            qpos[:, self._finger_q[hi]] = q[:, hi]
        frame = torch.minimum(self.frame[idx], self.bank.length[self.demo_idx[idx]] - 1)
        qpos[:, self._obj_cols] = self._obj_qpos_table[self.demo_idx[idx].numpy(), frame.numpy()]
        return qpos

    def _step(self, tensordict):
        cfg, n, h = self.cfg, self.num_worlds, self.num_hands
        a = tensordict.get(K.ACTION).clamp(-1.0, 1.0)
        alpha = cfg.residual_smoothing
        if alpha > 0 and K.BASE_ACTION in tensordict.keys():
            base = tensordict.get(K.BASE_ACTION)
            self._residual = alpha * self._residual + (1.0 - alpha) * (a - base)
            a = (base + self._residual).clamp(-1.0, 1.0)
        a = a.reshape(n, h, 18)
        q_target = self.q_lower + 0.5 * (a[..., :12] + 1.0) * (self.q_upper - self.q_lower)
        ref_p, ref_q = self.ref("wrist_pos", 1), self.ref("wrist_quat", 1)
        tgt_p = ref_p + cfg.wrist_pos_range * a[..., 12:15]
        if cfg.wrist_lead:  # the lead rotation (reference angular velocity) composes on the left
            tgt_p = tgt_p + self._lead[0] * self.ref("wrist_linvel", 1)
            rv = torch.stack([cfg.wrist_rot_range * a[..., 15:18], self._lead[1] * self.ref("wrist_angvel", 1)])
            dq = quat_from_rotvec(rv)
            tgt_q = _quat_mul(_quat_mul(dq[1], dq[0]), ref_q)
        else:
            tgt_q = _quat_mul(quat_from_rotvec(cfg.wrist_rot_range * a[..., 15:18]), ref_q)
        be = self.backend  # the inputs are written in place; the wrist servos' ctrl stays 0 (they track mocap)
        be.ctrl[:, self._finger_act] = q_target.numpy()
        be.mocap_pos[:, self._mocap] = tgt_p.numpy()
        be.mocap_quat[:, self._mocap] = tgt_q.numpy()
        self._apply_curricula()
        bad = torch.as_tensor(be.step())
        self.frame += 1
        self._ref_rows.clear()
        self.steps += 1
        self.env_steps += 1
        obs = self._observe()
        ctx = self._reward_context(obs)
        reward, terms = self.reward(ctx)
        cause = self._failures(obs, ctx, bad)
        terminated = (cause > 0).unsqueeze(-1)
        truncated = (self.frame >= self._last_frame).unsqueeze(-1) & ~terminated
        obs[K.REWARD] = reward.unsqueeze(-1)
        for name, val in terms.items():
            obs[self._reward_keys[name]] = val.unsqueeze(-1)
        obs.update({K.SUCCESS: truncated, K.FAILURE_CAUSE: cause, K.TERMINATED: terminated, K.TRUNCATED: truncated,
                    K.DONE: terminated | truncated})
        return TensorDict(obs, batch_size=[n])

    # -- observation and reward context -----------------------------------------------------
    def _observe(self, reset: torch.Tensor | None = None) -> dict:
        """The raw observation leaves of every world (a dict; the step adds reward and done keys)."""
        be, n = self.backend, self.num_worlds
        f32 = lambda a: torch.from_numpy(a).float()
        qpos, qvel, sens = f32(be.qpos), f32(be.qvel), f32(be.sensordata)
        self._sens = sens  # float32 sensordata of this step, also read by _reward_context
        wq, wv = qpos[:, self._i_wq], qvel[:, self._i_wv]  # [n, h, 4], [n, h, 3]
        ww = _rotate(wq, qvel[:, self._i_ww])  # the free joint's angular velocity is in the body frame
        body = sens[:, self._i_points]  # [n, h, 15, 3]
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
        obj_w = _rotate(obj_quat, vq[..., 3:])
        obj_com = obj_pos + _rotate(obj_quat, self._w_obj_ipos)
        f_sim = sens[:, self._i_pads].sum(-1)  # [n, h, 5]
        tip_force = net_contact_force(sens, self._distal_force_adr)  # [n, h, 5, 3]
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

    def _object_table(self) -> None:
        """Free-joint qpos of every scene object for every (demo, frame): the demo's own objects follow
        their trajectories, the others rest in the garage. Makes partial resets one gather."""
        b = self.bank
        self._obj_cols = np.concatenate([self._obj_q[n] for n in b.all_objects])
        table = np.zeros((b.num_demos, b.max_len, len(self._obj_cols)))
        for d in range(b.num_demos):
            for k, name in enumerate(b.all_objects):
                cols = slice(7 * k, 7 * k + 7)
                if name in b.demo_objects[d] and not self.cfg.hand_only:
                    pos, quat = b.demo_objects[d][name]
                    table[d, :, cols] = np.concatenate([pos, quat], 1)[: b.max_len]
                else:
                    table[d, :, cols] = np.r_[self._garage(k), 1.0, 0.0, 0.0, 0.0]
        self._obj_qpos_table = table

    def _assign_objects(self) -> None:
        """Per world and hand: the body id and free-joint dof indices of the object it tracks."""
        names = [[self.bank.obj_names[d][hi] for hi in range(self.num_hands)] for d in self.demo_idx.tolist()]
        self._w_obj_body = np.array([[self._obj_body[n] for n in row] for row in names])  # [N, H]
        self._w_obj_v = np.array([[self._obj_v[n] for n in row] for row in names])  # [N, H, 6]
        self._w_obj_mass = torch.tensor(self.mj_model.body_mass[self._w_obj_body] * 9.81, dtype=torch.float32)
        self._w_obj_ipos = torch.tensor(self.mj_model.body_ipos[self._w_obj_body], dtype=torch.float32)
        self._last_frame = self.bank.length[self.demo_idx] - 1  # [N]: a world's episode ends there
        self._rows = torch.arange(self.num_worlds)[:, None]
        self._i_obj_q = torch.as_tensor(np.array([[self._obj_q[n] for n in row] for row in names]))  # [N, H, 7]
        self._i_obj_v = torch.as_tensor(self._w_obj_v)
        # objects outside a world's demo are parked; _apply_curricula floats them against gravity
        parked = np.zeros((self.num_worlds, self.mj_model.nbody), dtype=bool)
        for w, d in enumerate(self.demo_idx.tolist()):
            for name in self.bank.all_objects:
                if self.cfg.hand_only or name not in self.bank.demo_objects[d]:
                    parked[w, self._obj_body[name]] = True
        self._parked = parked  # [N, nbody]

    def _reward_context(self, td) -> RewardContext:
        n, h = self.num_worlds, self.num_hands
        tau, wrench = self._sens[:, self._i_tau], self._sens[:, self._i_wrench]  # [n, h, 12], [n, h, 6]
        return RewardContext({
            "tip_pos": td[K.TIP_POS], "ref_tip_pos": self.ref("tips"),
            "body_pos": td[K.BODY_POS], "ref_body_pos": self.ref("bodies"),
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

    def physics_scales(self) -> tuple[float, float]:
        """(gravity scale, object friction scale) of the kinematic baseline's curricula: gravity 0 -> 1
        and friction x``friction_scale_start`` -> x1, linearly in env steps; (1, 1) in evaluation."""
        c = self.cfg
        if self.eval_mode:
            return 1.0, 1.0
        g = min(1.0, self.env_steps / c.gravity_curriculum_steps) if c.gravity_curriculum_steps > 0 else 1.0
        f = 1.0
        if c.friction_curriculum_steps > 0:
            f = 1.0 + (c.friction_scale_start - 1.0) * max(0.0, 1.0 - self.env_steps / c.friction_curriculum_steps)
        return g, f

    def _apply_curricula(self) -> None:
        scales = self.physics_scales()
        if scales == self._physics_scales:
            return
        m, (g, f) = self.mj_model, scales
        m.opt.gravity[:] = self._g0 * g
        m.geom_friction[self._obj_geoms, 0] = self._friction0 * f
        xfrc = np.zeros_like(self.backend.xfrc)  # parked objects keep floating: compensation follows gravity
        xfrc[..., 2] = np.where(self._parked, m.body_mass[None, :] * -m.opt.gravity[2], 0.0)
        self.backend.set_xfrc(xfrc)
        self._physics_scales = scales

    def curriculum_scale(self) -> float:
        c = self.cfg
        if self.eval_mode:
            return c.curriculum_start
        return float((2 * np.e) ** (-self.env_steps / c.curriculum_steps) * (c.curriculum_start - c.curriculum_end)
                     + c.curriculum_end)

    def _failures(self, td, ctx, bad) -> torch.Tensor:
        c, n = self.cfg, self.num_worlds
        s = self.curriculum_scale() / 0.7
        tip_err = error(ctx, "tip_pos")  # [n, h, 5], shared with the reward kernels
        hand_fail = (tip_err > self._tip_threshold * s).flatten(1).any(-1)
        joint_fail = ((level_error(ctx, "level1") > c.level1_threshold * s) |
                      (level_error(ctx, "level2") > c.level2_threshold * s)).any(-1)
        s3 = (self.curriculum_scale() ** 3) / 0.343
        obj_err = error(ctx, "obj_pos").amax(-1)
        rot_err = error(ctx, "obj_quat", "angle").amax(-1) * (180.0 / np.pi)
        # missed contact: the human finger touches (< 5 mm) but the robot finger felt nothing for k steps
        want = ctx["ref_tip_distance"] < c.missed_contact_distance
        felt = ctx["f_sim"] > 1e-3
        self.missed = torch.where(want & ~felt, self.missed + 1, torch.zeros_like(self.missed))
        missed = (self.missed >= c.missed_contact_steps).any(-1).any(-1)
        armed = self.steps >= c.grace_steps
        rules = [(hand_fail, c.terminate_on_hand), (joint_fail, c.terminate_on_hand),
                 (obj_err > c.obj_pos_threshold * s3, c.terminate_on_object),
                 (rot_err > c.obj_rot_threshold_deg * s3, c.terminate_on_object), (missed, c.missed_contact)]
        # the first failing rule (codes 1..5 in FAILURE_CAUSES order) names the cause
        fired = torch.stack([cond if on else torch.zeros_like(cond) for cond, on in rules], -1) & armed[:, None]
        cause = torch.where(fired.any(-1), fired.to(torch.uint8).argmax(-1) + 1, 0)
        # the kinematic baseline's sanity check: implausible speeds mean the physics blew up
        lin = torch.stack([td[K.WRIST_LINVEL], td[K.OBJ_LINVEL]], 1).reshape(n, -1, 3)
        ang = torch.stack([td[K.WRIST_ANGVEL], td[K.OBJ_ANGVEL]], 1).reshape(n, -1, 3)
        wild = (torch.linalg.norm(lin, dim=-1).amax(-1) > c.max_linvel) | \
               (torch.linalg.norm(ang, dim=-1).amax(-1) > c.max_angvel)
        return torch.where(bad | wild, 6, cause)


def replay_command(q_next, f_next, q_lower, q_upper, grip, joint_finger, flex_mask) -> torch.Tensor:
    """PD replay: finger targets = the reference joints of the next frame (normalised to [-1, 1] over
    the joint limits), wrist offset 0. ``grip`` (rad per N) closes each finger's flexion joints in
    proportion to the human force of the next frame, so that a replayed grasp squeezes instead of only
    touching (0 gives the pure kinematic replay). q_next [..., H, 12], f_next [..., H, 5] -> [..., 18 H]."""
    q = q_next + grip * f_next[..., joint_finger] * flex_mask if grip else q_next
    a = (2.0 * (q - q_lower) / (q_upper - q_lower) - 1.0).clamp(-1, 1)
    out = torch.cat([a, a.new_zeros(*a.shape[:-1], 6)], -1)
    return out.flatten(-2)


def _rotate(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    w, xyz = q[..., :1], q[..., 1:]
    t = 2.0 * torch.cross(xyz, v, dim=-1)
    return v + w * t + torch.cross(xyz, t, dim=-1)


def _world_to_body(q: np.ndarray, w: np.ndarray) -> np.ndarray:
    qc = q * np.array([1.0, -1.0, -1.0, -1.0])
    return _rotate(torch.as_tensor(qc, dtype=torch.float64), torch.as_tensor(w, dtype=torch.float64)).numpy()

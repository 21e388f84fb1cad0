"""Observation transforms. Each adds its keys (at reset too), declares their specs, and works on a
bare TensorDict holding the env's raw leaves (reference-based ones carry the :class:`DemoBank`).

Per-hand features are concatenated over hands along the last dim.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs import Transform

from .. import keys as K
from ..retarget.kinematics import TRACKED_FRAMES
from .demos import DemoBank
from ..sim.geometry import quat_conj, quat_mul

NB = len(TRACKED_FRAMES)  # the observation's bodies: the first NB of the HAND_BODIES
FUTURE_DIM = 23 + 9 * NB + 23 + (NB + 1)  # 197 per future frame and hand
PRIVILEGED_DIM = 14 + 20 + 15


class _Feature(Transform):
    """Computes ``out_keys`` from a TensorDict; subclasses implement ``compute`` and ``dims``."""

    dims: dict[str, int]

    def __init__(self, in_keys, out_keys):
        super().__init__(in_keys=list(in_keys), out_keys=list(out_keys))

    def compute(self, td: TensorDictBase) -> dict[str, torch.Tensor]:
        raise NotImplementedError

    def _call(self, td: TensorDictBase) -> TensorDictBase:
        for k, v in self.compute(td).items():
            td.set(k, v)
        return td

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        return self._call(td)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict_reset)

    def transform_observation_spec(self, spec: Composite) -> Composite:
        for k in self.out_keys:
            spec[k] = Unbounded(shape=(*spec.shape, self.dims[k]), dtype=torch.float32)
        return spec


def _hands(x: torch.Tensor, h: int) -> torch.Tensor:
    return x.reshape(*x.shape[:-1], h, -1)


class Proprioception(_Feature):
    """proprio = per hand [q (12), cos q, sin q, wrist quat (4), wrist lin vel (3), ang vel (3)] = 46."""

    def __init__(self, num_hands: int):
        super().__init__([K.JOINT_POS, K.WRIST_QUAT, K.WRIST_LINVEL, K.WRIST_ANGVEL], [K.PROPRIO])
        self.h = num_hands
        self.dims = {K.PROPRIO: 46 * num_hands}

    def compute(self, td):
        q = _hands(td[K.JOINT_POS], self.h)
        parts = [q, torch.cos(q), torch.sin(q), _hands(td[K.WRIST_QUAT], self.h), _hands(td[K.WRIST_LINVEL], self.h),
                 _hands(td[K.WRIST_ANGVEL], self.h)]
        return {K.PROPRIO: torch.cat(parts, -1).flatten(-2)}


class _BankFeature(_Feature):
    def __init__(self, bank: DemoBank, in_keys, out_keys):
        super().__init__([K.DEMO_INDEX, K.FRAME, *in_keys], out_keys)
        self.bank = bank
        self.h = len(bank.sides)

    def rows(self, td, offset=0):
        """Packed reference rows at frame + offset; slice fields with ``self.bank.field``."""
        return self.bank.rows(td[K.DEMO_INDEX], td[K.FRAME], offset)


class TactileTargets(_BankFeature):
    """tactile_target = F_human at t (5 N per hand); tip_distance = human fingertip-object distance (m)."""

    def __init__(self, bank: DemoBank):
        super().__init__(bank, [], [K.TACTILE_TARGET, K.TIP_DISTANCE])
        self.dims = {K.TACTILE_TARGET: 5 * self.h, K.TIP_DISTANCE: 5 * self.h}

    def compute(self, td):
        rows = self.rows(td)
        return {K.TACTILE_TARGET: self.bank.field(rows, "f_human").flatten(-2),
                K.TIP_DISTANCE: self.bank.field(rows, "tip_distance").flatten(-2)}


class ShapeCode(_BankFeature):
    """bps = the BPS code (128) of each hand's object (shape only)."""

    def __init__(self, bank: DemoBank):
        super().__init__(bank, [], [K.BPS])
        self.dims = {K.BPS: 128 * self.h}

    def compute(self, td):
        return {K.BPS: self.bank.bps[td[K.DEMO_INDEX]].flatten(-2)}


def _pose_block(p, q, v, w, rp, rq, rv, rw):
    """23 = [ref-p delta 3, ref vel 3, vel delta 3, ref quat 4, quat delta 4, ref angvel 3, angvel delta 3]."""
    return torch.cat([rp - p, rv, rv - v, rq, quat_mul(q, quat_conj(rq)), rw, rw - w], -1)


class FutureReference(_BankFeature):
    """future_ref: for each of the next ``horizon`` reference frames and each hand, the wrist block (23),
    tracked-body deltas/velocities (15 x 9), the object block (23) and object-to-body distances (16).
    The tracked bodies are the first :data:`NB` of the env's (and the bank's) body arrays."""

    def __init__(self, bank: DemoBank, horizon: int = 1):
        super().__init__(bank, [K.WRIST_POS, K.WRIST_QUAT, K.WRIST_LINVEL, K.WRIST_ANGVEL, K.BODY_POS, K.BODY_VEL,
                                K.OBJ_POS, K.OBJ_QUAT, K.OBJ_LINVEL, K.OBJ_ANGVEL], [K.FUTURE_REF])
        self.horizon = int(horizon)
        if self.horizon < 1:
            raise ValueError(f"obs.future_horizon must be >= 1, got {horizon}")
        self.dims = {K.FUTURE_REF: FUTURE_DIM * self.horizon * self.h}

    def compute(self, td):
        h = self.h
        p, q = _hands(td[K.WRIST_POS], h), _hands(td[K.WRIST_QUAT], h)
        v, w = _hands(td[K.WRIST_LINVEL], h), _hands(td[K.WRIST_ANGVEL], h)
        op, oq = _hands(td[K.OBJ_POS], h), _hands(td[K.OBJ_QUAT], h)
        ov, ow = _hands(td[K.OBJ_LINVEL], h), _hands(td[K.OBJ_ANGVEL], h)
        bp, bv = td[K.BODY_POS][..., :NB, :], td[K.BODY_VEL][..., :NB, :]
        out = []
        for k in range(1, self.horizon + 1):
            rows = self.rows(td, k)
            r = {n: self.bank.field(rows, n) for n in ("wrist_pos", "wrist_quat", "wrist_linvel", "wrist_angvel",
                                                       "bodies", "body_vel", "obj_pos", "obj_quat", "obj_linvel",
                                                       "obj_angvel")}
            wrist = _pose_block(p, q, v, w, r["wrist_pos"], r["wrist_quat"], r["wrist_linvel"], r["wrist_angvel"])
            rb, rbv = r["bodies"][..., :NB, :], r["body_vel"][..., :NB, :]
            bodies = torch.cat([rb - bp, rbv, rbv - bv], -1).flatten(-2)
            obj = _pose_block(op, oq, ov, ow, r["obj_pos"], r["obj_quat"], r["obj_linvel"], r["obj_angvel"])
            pts = torch.cat([bp, p[..., None, :]], -2)
            o2j = torch.linalg.norm(r["obj_pos"][..., None, :] - pts, dim=-1)
            out.append(torch.cat([wrist, bodies, obj, o2j], -1))
        return {K.FUTURE_REF: torch.cat(out, -1).flatten(-2)}


class PrivilegedState(_Feature):
    """privileged (49 per hand): object position relative to the wrist, quaternion, linear and angular
    velocity, weight (14); fingertip contact force vectors and magnitudes (20); joint velocities (12)
    and the object's centre of mass relative to the wrist (3). Critic only."""

    def __init__(self, num_hands: int):
        super().__init__([K.WRIST_POS, K.OBJ_POS, K.OBJ_QUAT, K.OBJ_LINVEL, K.OBJ_ANGVEL, K.OBJ_WEIGHT, K.TIP_FORCE,
                          K.JOINT_VEL, K.OBJ_COM], [K.PRIVILEGED])
        self.h = num_hands
        self.dims = {K.PRIVILEGED: PRIVILEGED_DIM * num_hands}

    def compute(self, td):
        h = self.h
        wp = _hands(td[K.WRIST_POS], h)
        f = td[K.TIP_FORCE]
        force = torch.cat([f, torch.linalg.norm(f, dim=-1, keepdim=True)], -1).flatten(-2)
        parts = [_hands(td[K.OBJ_POS], h) - wp, _hands(td[K.OBJ_QUAT], h), _hands(td[K.OBJ_LINVEL], h),
                 _hands(td[K.OBJ_ANGVEL], h), _hands(td[K.OBJ_WEIGHT], h), force, _hands(td[K.JOINT_VEL], h),
                 _hands(td[K.OBJ_COM], h) - wp]
        return {K.PRIVILEGED: torch.cat(parts, -1).flatten(-2)}


class AssembleObservation(_Feature):
    """observation / critic_observation = the configured key lists concatenated in order (no sorting)."""

    def __init__(self, actor_keys, critic_keys, dims: dict[str, int]):
        bad = [k for k in actor_keys if k in K.PRIVILEGED_KEYS]
        if bad:
            raise ValueError(f"obs.actor may not contain privileged keys: {bad}")
        self.actor_keys, self.critic_keys = list(actor_keys), list(critic_keys)
        super().__init__(sorted(set(self.actor_keys) | set(self.critic_keys)), [K.OBSERVATION, K.CRITIC_OBSERVATION])
        missing = [k for k in self.actor_keys + self.critic_keys if k not in dims]
        if missing:
            raise KeyError(f"obs: unknown observation keys {missing}; available: {sorted(dims)}")
        self.dims = {K.OBSERVATION: sum(dims[k] for k in self.actor_keys),
                     K.CRITIC_OBSERVATION: sum(dims[k] for k in self.critic_keys)}

    def compute(self, td):
        return {K.OBSERVATION: torch.cat([td[k] for k in self.actor_keys], -1),
                K.CRITIC_OBSERVATION: torch.cat([td[k] for k in self.critic_keys], -1)}


def observation_transforms(bank: DemoBank, actor_keys, critic_keys, horizon: int = 1) -> list[Transform]:
    h = len(bank.sides)
    feats = [Proprioception(h), TactileTargets(bank), FutureReference(bank, horizon), ShapeCode(bank),
             PrivilegedState(h)]
    dims = {k: v for f in feats for k, v in f.dims.items()}
    return feats + [AssembleObservation(actor_keys, critic_keys, dims)]

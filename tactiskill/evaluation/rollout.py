"""Batched evaluation rollouts: every sequence of a split from frame 0, deterministic policy.

One world per sequence; each world is recorded until its first ``done`` (success at the sequence's
end, or a termination). The recorded traces feed :mod:`tactiskill.evaluation.metrics`, the force plots and the
videos (``qpos`` replays the simulated state).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs import ExplorationType, set_exploration_type
from torchrl.envs.utils import step_mdp

from .. import keys as K
from ..envs.config import FAILURE_CAUSES
from .metrics import HandTrace, episode_metrics


@dataclass
class Episode:
    sequence: str
    steps: int
    completed: bool
    cause: str
    hands: list[HandTrace]
    qpos: np.ndarray  # [T, nq] simulated
    ref_qpos: np.ndarray  # [T, nq] the reference (retargeted hand, demo objects)
    reward: float  # summed env reward
    objects: list[str]  # each hand's object
    meshes: list[str]  # their mesh files
    terms: dict[str, float]  # each weighted reward term's mean per-step value


def rollout(env, policy, max_steps: int | None = None) -> list[Episode]:
    """Roll ``policy`` (a TensorDict module writing ``action``) on ``env`` (eval mode, one world per
    demo) and return one :class:`Episode` per world."""
    be = env.base_env
    bank, n, h = be.bank, be.num_envs, be.num_hands
    if n != bank.num_demos:
        raise ValueError(f"rollout: the eval env needs one world per sequence ({bank.num_demos}), has {n}")
    horizon = int(bank.length.max()) - 1 if max_steps is None else int(max_steps)
    rec = {k: [] for k in ("obj_pos", "obj_quat", "body_pos", "tip_pos", "f_sim", "ref_obj_pos", "ref_obj_quat",
                           "ref_bodies", "ref_tips", "f_human", "qpos", "ref_qpos", "human_bodies", "human_tips")}
    alive = torch.ones(n, dtype=torch.bool)
    steps = torch.zeros(n, dtype=torch.long)
    completed = torch.zeros(n, dtype=torch.bool)
    cause = torch.zeros(n, dtype=torch.long)
    total = torch.zeros(n)
    terms = {t: torch.zeros(n) for t in be.reward.active_terms}
    td = env.reset()
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(horizon):
            td = policy(td)
            td = env.step(td)
            nxt = td["next"].cpu()  # the bookkeeping is on the host whatever the env's device
            _record(rec, nxt, be, h)
            done = nxt[K.DONE].reshape(n)
            steps += alive.long()
            total += torch.where(alive, nxt[K.REWARD].reshape(n), torch.zeros(n))
            for t, acc in terms.items():
                acc += torch.where(alive, nxt[K.reward_key(t)].reshape(n), torch.zeros(n))
            newly = alive & done
            completed |= newly & nxt[K.SUCCESS].reshape(n)
            cause = torch.where(newly, nxt[K.FAILURE_CAUSE].reshape(n), cause)
            alive &= ~done
            if not alive.any():
                break
            td = _step_mdp(td)
    be.reward.check()
    data = {k: np.stack(v, 1) for k, v in rec.items()}  # [n, T, ...]
    out = []
    for w in range(n):
        t = max(int(steps[w]), 1)
        hands = [HandTrace(obj_pos=data["obj_pos"][w, :t, hi], obj_pos_ref=data["ref_obj_pos"][w, :t, hi],
                           obj_quat=data["obj_quat"][w, :t, hi], obj_quat_ref=data["ref_obj_quat"][w, :t, hi],
                           joint_pos=data["body_pos"][w, :t, hi], joint_pos_ref=data["ref_bodies"][w, :t, hi],
                           tip_pos=data["tip_pos"][w, :t, hi], tip_pos_ref=data["ref_tips"][w, :t, hi],
                           f_sim=data["f_sim"][w, :t, hi], f_gt=data["f_human"][w, :t, hi],
                           joint_pos_human=data["human_bodies"][w, :t, hi], tip_pos_human=data["human_tips"][w, :t, hi])
                 for hi in range(h)]
        d = int(be.demo_idx[w])
        out.append(Episode(bank.ids[d], t, bool(completed[w]), FAILURE_CAUSES[int(cause[w])], hands, data["qpos"][w, :t],
                           data["ref_qpos"][w, :t], float(total[w]), list(bank.obj_names[d]),
                           [bank.obj_mesh[o] for o in bank.obj_names[d]], {k: float(v[w]) / t for k, v in terms.items()}))
    return out


def _step_mdp(td: TensorDictBase) -> TensorDictBase:
    return step_mdp(td, keep_other=False, exclude_action=True)


def _record(rec: dict, nxt: TensorDictBase, be, h: int) -> None:
    n = be.num_envs
    host = lambda x: x.cpu().numpy()
    hand = lambda key, d: nxt[key].reshape(n, h, d).numpy().copy()
    rec["obj_pos"].append(hand(K.OBJ_POS, 3))
    rec["obj_quat"].append(hand(K.OBJ_QUAT, 4))
    rec["body_pos"].append(nxt[K.BODY_POS].numpy().copy())
    rec["tip_pos"].append(nxt[K.TIP_POS].numpy().copy())
    rec["f_sim"].append(hand(K.F_SIM, 5))
    rec["ref_obj_pos"].append(host(be.ref("obj_pos")))
    rec["ref_obj_quat"].append(host(be.ref("obj_quat")))
    rec["ref_bodies"].append(host(be.ref("bodies")))
    rec["ref_tips"].append(host(be.ref("tips")))
    rec["f_human"].append(host(be.ref("f_human")))
    rec["human_bodies"].append(host(be.bank.at("human_bodies", be.demo_idx, be.frame)))
    rec["human_tips"].append(host(be.bank.at("human_tips", be.demo_idx, be.frame)))
    rec["qpos"].append(np.asarray(be.backend.qpos, dtype=np.float32).copy())
    rec["ref_qpos"].append(be.reference_qpos().astype(np.float32))


def score(episodes: list[Episode], tau_c: float = 0.3) -> list[dict]:
    """Per-episode metric rows (see :mod:`tactiskill.evaluation.metrics`), with sequence id, steps and cause."""
    rows = []
    for ep in episodes:
        row = {"sequence": ep.sequence, "steps": ep.steps, "cause": ep.cause, "return": ep.reward}
        row.update(episode_metrics(ep.hands, ep.completed, tau_c))
        rows.append(row)
    return rows

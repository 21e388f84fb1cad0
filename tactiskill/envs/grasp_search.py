"""Grasps checked in the physics: a per-sequence wrist and finger offset found by rolling out the base.

The tactile-constrained refinement places the reference hand on the object by geometry alone; whether
the PD replay of its command reference then holds the object is a question only the physics answers
(the default data: 6 of its 11 single-hand lifts, ``benchmarks/lifts.py``). With
``dataset.grasp_search.iters > 0`` each sequence's reference gets one offset per hand, found with the
cross-entropy method over batched rollouts of the replay (or, with ``base: force``, of the force base's law,
:mod:`.force_seek`, with the run's ``base=force`` settings) in the tracking env, under the evaluation's
settings (frame 0, full gravity, its terminations):

    theta = (dp [3], dr [3], dd [5], dy)    wrist translation (m) and rotation vector (rad), both in the
                                            wrist's own frame, an extra flexion (rad) of each finger's flexion
                                            joints and a turn (rad) of the thumb's yaw joint (its opposition);
                                            under the force base dd is not searched (its loop sets the flexion)

applied with a weight w(t) that rises over ``ramp_s`` before the hand's first contact (the glove's
``contact``), is 1 while it touches and falls over ``ramp_s`` after its last: the reference wrist pose
(hence its fingertips and bodies, moved rigidly) and the command reference ``q_cmd``; the posture ``q`` is
unchanged. The cost of a candidate is a mean over the frames from the first contact on of

    |p_obj - p_ref| / env.obj_pos_threshold + angle(R_obj, R_ref) / env.obj_rot_threshold_deg     (clipped)
      + force_weight * mean_i |F_sim,i - F_human,i| / 3 N                                        (SR_tac's bound)

where a frame after the episode has terminated costs the clipped maximum (and F_sim = 0), plus ``prior`` x
the offset's squared size in units of the search's spread (staying near the human's grasp), plus 100 for a
physics blow-up. So a candidate that completes the episode and presses as the human does costs least. The
unmodified reference is always a candidate, so the chosen offset never costs more than none. Like the
refinement and the commanded depth it reads the object's recorded trajectory and the glove (its contact
timing and forces) at retargeting time; no policy sees a tactile signal at run time, and every ablation
row tracks the same reference.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import time
from dataclasses import asdict, dataclass

import numpy as np
import torch

from .. import keys as K
from ..io import atomic_write_text
from ..sim import geometry as G
from ..timing import phase
from .config import FAILURE_CAUSES, EnvConfig
from .force_seek import ForceSeek
from .tracking_env import replay_command

log = logging.getLogger(__name__)
SEARCH_VERSION = 2
SEARCH_BASES = ("replay", "force")
N_PARAMS = 12  # per hand: dp (3), dr (3), dd (5), dy (1)
MTFE_SCALE = 3.0  # N, the force error the cost counts as one unit (SR_tac's MTFE bound)
POS_CLIP, TURN_CLIP = 0.1, 90.0  # m, degrees: the largest object error a frame counts (a frame after a termination: both)


@dataclass(frozen=True)
class SearchConfig:
    iters: int = 0  # cross-entropy iterations (0: off, the references as retargeted)
    samples: int = 32  # candidates per iteration (one world each)
    elites: int = 6  # the best candidates the next iteration's distribution is fitted to
    pos_std: float = 0.015  # m, initial spread of the wrist translation
    rot_std: float = 0.15  # rad, initial spread of the wrist rotation
    depth_std: float = 0.1  # rad, initial spread of each finger's extra flexion
    pos_max: float = 0.04  # m, bound of each translation component
    rot_max: float = 0.35  # rad, bound of each rotation component
    depth_min: float = -0.15  # rad, bounds of the extra flexion
    depth_max: float = 0.3
    yaw_std: float = 0.0  # rad, initial spread of the thumb's yaw turn (0: the yaw is not searched)
    yaw_max: float = 0.4  # rad, bound of the yaw turn
    ramp_s: float = 0.25  # s, the offset's ramp before the first and after the last contact
    prior: float = 0.1  # weight of the offset's size (in spreads, mean square) in the cost
    force_weight: float = 1.0  # weight of the fingers' force error (|F_sim - F_human| / 3 N, the SR_tac bound) in the cost
    seed: int = 0
    restarts: int = 1  # searches from seeds seed, seed + 1, ...; the lowest cost is kept
    base: str = "replay"  # the base the candidates are rolled out with: replay, or force (the run's base=force law)

    def __post_init__(self):
        if self.base not in SEARCH_BASES:
            raise ValueError(f"dataset.grasp_search.base: unknown base {self.base!r}; choose one of {SEARCH_BASES}")
        if self.iters < 0 or self.samples < 2 or not 1 <= self.elites < self.samples or self.restarts < 1:
            raise ValueError(f"dataset.grasp_search: need iters >= 0, samples >= 2, 1 <= elites < samples and restarts >= 1, "
                             f"got iters={self.iters} samples={self.samples} elites={self.elites} restarts={self.restarts}")
        if min(self.pos_std, self.rot_std, self.depth_std, self.pos_max, self.rot_max, self.yaw_max) <= 0 or self.yaw_std < 0 \
                or self.depth_min >= self.depth_max:
            raise ValueError("dataset.grasp_search: spreads and bounds must be > 0 (yaw_std >= 0) and depth_min < depth_max")

    def runs(self) -> list[SearchConfig]:
        """One single search per restart, each from its own seed (each cached on its own)."""
        return [dataclasses.replace(self, seed=self.seed + k, restarts=1) for k in range(self.restarts)]

    def spread(self, hands: int) -> torch.Tensor:
        """[hands * 12] each parameter's initial spread; 0 where it is not searched: the yaw with ``yaw_std`` 0,
        the extra flexion under the force base (whose own loop sets the flexion from the posture)."""
        depth = 0.0 if self.base == "force" else self.depth_std
        s = [self.pos_std] * 3 + [self.rot_std] * 3 + [depth] * 5 + [self.yaw_std]
        return torch.tensor(s * hands, dtype=torch.float64)

    def bounds(self, hands: int) -> tuple[torch.Tensor, torch.Tensor]:
        hi = [self.pos_max] * 3 + [self.rot_max] * 3 + [self.depth_max] * 5 + [self.yaw_max]
        lo = [-self.pos_max] * 3 + [-self.rot_max] * 3 + [self.depth_min] * 5 + [-self.yaw_max]
        return torch.tensor(lo * hands, dtype=torch.float64), torch.tensor(hi * hands, dtype=torch.float64)


def blend(contact: np.ndarray, rate_hz: float, ramp_s: float) -> np.ndarray:
    """w(t) [T] of one hand from its contact flags [T, 5]: 0 before first contact - ramp, 1 from the first to
    the last contact, 0 after the last + ramp (linear ramps); all 0 for a hand that never touches."""
    on = np.flatnonzero(np.asarray(contact).any(-1))
    t = np.arange(len(contact), dtype=np.float64)
    if not len(on):
        return np.zeros(len(contact))
    r = max(ramp_s * rate_hz, 1.0)
    return np.clip((t - (on[0] - r)) / r, 0, 1) * np.clip(((on[-1] + r) - t) / r, 0, 1)


def weights(contact: np.ndarray, rate_hz: float, ramp_s: float) -> torch.Tensor:
    """w(t) [T, H] of every hand (:func:`blend`) from the contact flags [T, H, 5]."""
    return torch.from_numpy(np.stack([blend(contact[:, i], rate_hz, ramp_s) for i in range(contact.shape[1])], 1)).float()


def first_contact(contact: np.ndarray) -> int:
    """The first frame any hand touches (the cost counts from it); len(contact) if none does."""
    touching = np.flatnonzero(np.asarray(contact).any((1, 2)))
    return int(touching[0]) if len(touching) else len(contact)


MOVED = ("wrist_pos", "wrist_quat", "tips", "bodies", "q_cmd")  # the bank fields an offset writes


def reference_fields(bank, d: int) -> dict:
    """Copies of demo ``d``'s :data:`MOVED` fields over its frames (what an offset is applied to)."""
    length = int(bank.length[d])
    return {k: getattr(bank, k)[d, :length].clone() for k in MOVED}


def apply_offset(bank, d: int, base: dict, theta: torch.Tensor, w: torch.Tensor, joint_finger, flex_mask) -> None:
    """Write demo ``d`` of ``bank`` as the reference ``base`` (its unmodified fields of one demo) moved by
    ``theta`` [H * 12] with weights ``w`` [T, H] (in place; see the module's docstring)."""
    h, t = w.shape[1], len(w)
    th = theta.reshape(h, N_PARAMS).to(torch.float32)
    wp, wq = base["wrist_pos"], base["wrist_quat"]  # [T, H, 3], [T, H, 4]
    new_p = wp + G.quat_rotate(wq, w[..., None] * th[:, :3])
    new_q = G.quat_mul(wq, G.quat_from_rotvec(w[..., None] * th[:, 3:6]))  # the rotation in the wrist's frame
    rel = G.quat_mul(new_q, G.quat_conj(wq))  # world-frame turn that carries the hand's points along

    on = (w > 0) & (th.abs().amax(-1) > 0)  # [T, H]: where no offset applies the reference stays bit for bit
    def move(x):  # [T, H, P, 3] rigidly with the wrist
        moved = new_p[:, :, None] + G.quat_rotate(rel[:, :, None].expand(*x.shape[:-1], 4), x - wp[:, :, None])
        return torch.where(on[:, :, None, None], moved, x)

    new_p, new_q = torch.where(on[..., None], new_p, wp), torch.where(on[..., None], new_q, wq)
    bank.wrist_pos[d, :t] = new_p
    bank.wrist_quat[d, :t] = new_q
    bank.tips[d, :t] = move(base["tips"])
    bank.bodies[d, :t] = move(base["bodies"])
    turn = th[:, 6:11][:, joint_finger] * flex_mask + th[:, 11:] * (1 - flex_mask)  # [H, 12]: flexion, the thumb's yaw
    bank.q_cmd[d, :t] = base["q_cmd"] + w[..., None] * turn


def _command(env, td, law: ForceSeek | None, state: dict) -> torch.Tensor:
    """The base's finger command for the env's current frame: the PD replay of the command reference, or the
    force-seeking replay (``law``; its offset and ceilings kept in ``state``, the offset from zero at the rollout's reset)."""
    nxt = lambda name: env.bank.at(name, env.demo_idx, env.frame, 1)  # noqa: E731
    if law is None:
        return replay_command(nxt("q_cmd"), env.q_lower, env.q_upper)
    f = td[K.F_SIM].reshape(env.num_envs, env.num_hands, 5)
    o = state.get("offset", torch.zeros_like(f))
    if "ceilings" not in state:
        state["ceilings"] = law.ceilings(f.device)
    state["offset"] = o = law.offset(o, nxt("f_human"), f, state["ceilings"])
    return law.command(nxt("q"), nxt("q_cmd"), o, env.joint_finger, env.flex_mask, env.q_lower, env.q_upper)


def _rollout_cost(env, base_fields: dict, thetas: torch.Tensor, w: torch.Tensor, cfg: EnvConfig, start: int,
                  force_weight: float, law: ForceSeek | None = None) -> torch.Tensor:
    """Cost [S] of each candidate offset, one world per candidate (the module's docstring); ``law``: roll out
    the force-seeking replay instead of the PD replay."""
    for i, th in enumerate(thetas):
        apply_offset(env.bank, i, base_fields, th, w, env.joint_finger, env.flex_mask)
    n, h, t_max = env.num_envs, env.num_hands, int(env.bank.length[0]) - 1
    physics = FAILURE_CAUSES.index("physics")
    dead_object = POS_CLIP / cfg.obj_pos_threshold + TURN_CLIP / cfg.obj_rot_threshold_deg
    td, state = env.reset(), {}
    err = torch.zeros(n, dtype=torch.float64)
    blown = torch.zeros(n, dtype=torch.bool)
    alive = torch.ones(n, dtype=torch.bool)
    count = 0
    with torch.no_grad():
        for f in range(t_max):
            a = _command(env, td, law, state)
            td = env.step(env.full_action_spec.zero().set(K.ACTION, a))["next"]
            cause = td[K.FAILURE_CAUSE]
            blown |= cause == physics
            alive &= cause == 0
            if f + 1 < start:
                continue
            pos = (td[K.OBJ_POS].reshape(n, h, 3) - env.ref("obj_pos")).norm(dim=-1).clamp(max=POS_CLIP)
            dot = (td[K.OBJ_QUAT].reshape(n, h, 4) * env.ref("obj_quat")).sum(-1).abs().clamp(max=1.0)
            turn = torch.rad2deg(2 * torch.acos(dot)).clamp(max=TURN_CLIP)
            step = (pos / cfg.obj_pos_threshold + turn / cfg.obj_rot_threshold_deg).mean(-1)
            dead = dead_object
            if force_weight:
                f_ref = env.ref("f_human")
                step = step + force_weight * (td[K.F_SIM].reshape(n, h, 5) - f_ref).abs().mean((-1, -2)) / MTFE_SCALE
                dead = dead + force_weight * f_ref.abs().mean((-1, -2)) / MTFE_SCALE
            err += torch.where(alive, step, dead).double()
            count += 1
    cost = err / max(count, 1) + 100.0 * blown.double()
    return torch.nan_to_num(cost, nan=1e6, posinf=1e6)  # a NaN state is a blow-up, never the best candidate


def search(env, scfg: SearchConfig, contact: np.ndarray, rate_hz: float, label: str = "", law: ForceSeek | None = None
           ) -> dict:
    """Cross-entropy search of one sequence's offset; ``env`` holds ``scfg.samples`` copies of the demo
    (one world each). ``contact`` [T, H, 5]; ``law``: the force base's, needed with ``scfg.base`` force.
    Returns {theta, cost, cost_none, seconds}."""
    if (scfg.base == "force") != (law is not None):
        raise ValueError(f"dataset.grasp_search.base={scfg.base} " + ("needs the force base's settings (run with base=force)"
                                                                       if law is None else "takes no force law"))
    t0 = time.perf_counter()
    bank, h = env.bank, env.num_hands
    base_fields = reference_fields(bank, 0)
    w, start = weights(contact, rate_hz, scfg.ramp_s), first_contact(contact)
    gen = torch.Generator().manual_seed(int(scfg.seed))
    spread, (lo, hi) = scfg.spread(h), scfg.bounds(h)
    mean, std = torch.zeros_like(spread), spread.clone()
    searched = spread > 0  # a parameter with no spread (yaw_std: 0) stays 0 and is left out of the prior
    best_theta, best_cost, cost_none = torch.zeros_like(spread), float("inf"), float("nan")
    for it in range(scfg.iters):
        thetas = (mean + std * torch.randn(scfg.samples, len(spread), generator=gen, dtype=torch.float64)).clamp(lo, hi)
        thetas[0] = 0.0 if it == 0 else best_theta  # the unmodified reference, then the best so far
        cost = _rollout_cost(env, base_fields, thetas, w, env.cfg, start, scfg.force_weight, law)
        cost = cost + scfg.prior * ((thetas[:, searched] / spread[searched]) ** 2).mean(-1)
        if it == 0:
            cost_none = float(cost[0])
        order = torch.argsort(cost)
        if float(cost[order[0]]) < best_cost:
            best_cost, best_theta = float(cost[order[0]]), thetas[order[0]].clone()
        elite = thetas[order[: scfg.elites]]
        mean, std = elite.mean(0), elite.std(0).clamp(min=0.1 * spread)
        log.info("grasp search %s: iteration %d/%d, best cost %.3f (none %.3f), %.0f s", label, it + 1, scfg.iters,
                 best_cost, cost_none, time.perf_counter() - t0)
    for i in range(scfg.samples):  # leave the bank as it was
        apply_offset(bank, i, base_fields, torch.zeros_like(spread), w, env.joint_finger, env.flex_mask)
    return {"theta": best_theta.tolist(), "cost": best_cost, "cost_none": cost_none,
            "seconds": round(time.perf_counter() - t0, 1)}


def search_key(demo_key: str, scfg: SearchConfig, ecfg: EnvConfig, extra: dict) -> str:
    """The cache key of one sequence's single search (one of :meth:`SearchConfig.runs`): its processed demo's
    key, the search's settings (its seed, not the number of restarts) and the env's, the objects' mass and
    friction (``extra``) and :data:`SEARCH_VERSION`."""
    h = hashlib.sha256()
    settings = {k: v for k, v in asdict(scfg).items() if k != "restarts"}
    for part in (demo_key, settings, asdict(ecfg), extra, SEARCH_VERSION):
        h.update(json.dumps(part, sort_keys=True, default=str).encode())
    return h.hexdigest()[:24]


def load_or_search(path, run) -> tuple[dict, bool]:
    """(the cached result at ``path`` (JSON), False), or (``run()``'s, written there atomically, True)."""
    if path.is_file():
        try:
            return json.loads(path.read_text()), False
        except (OSError, json.JSONDecodeError) as exc:
            log.warning("%s: unreadable grasp search result (%s); searching again", path, exc)
    out = run()
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(out))
    return out, True


def search_env_config(ecfg: EnvConfig) -> EnvConfig:
    """The env settings the search rolls out under, the evaluation's: frame 0, full gravity, the hand and object
    terminations on and no missed-contact rule, whatever the caller's (one reference for every use)."""
    return dataclasses.replace(ecfg, rsi=False, missed_contact=False, terminate_on_hand=True, terminate_on_object=True)


def apply_searched(bank, scfg: SearchConfig, keys: list[list[str]], make_search_env, joint_finger, flex_mask,
                   rate_hz: float, folder, law: ForceSeek | None = None) -> list[dict]:
    """Search (or read from ``folder``) every demo's offset and write it into ``bank`` (in place): of the
    restarts (:meth:`SearchConfig.runs`), the one of lowest cost. ``keys[d][k]``: the search key of demo d's
    restart k; ``make_search_env(d, seed)``: an env of ``scfg.samples`` worlds of demo d; ``law``: the force
    base's (with ``scfg.base`` force)."""
    results, t0, searched = [], time.perf_counter(), 0
    for d, demo_keys in enumerate(keys):
        label = bank.ids[d]
        length = int(bank.length[d])
        contact = bank.contact[d, :length].numpy()

        def run(rcfg: SearchConfig):
            with phase("grasp search"):
                env = make_search_env(d, rcfg.seed)
                try:
                    return search(env, rcfg, contact, rate_hz, label, law)
                finally:
                    env.close()

        tries, new = [], False
        for rcfg, key in zip(scfg.runs(), demo_keys, strict=True):
            res, fresh = load_or_search(folder / f"{key}.json", lambda rcfg=rcfg: run(rcfg))
            tries.append(res)
            new |= fresh
        k = min(range(len(tries)), key=lambda i: tries[i]["cost"])
        res = {**tries[k], "restart": k}
        apply_offset(bank, d, reference_fields(bank, d), torch.tensor(res["theta"], dtype=torch.float64),
                     weights(contact, rate_hz, scfg.ramp_s), joint_finger, flex_mask)
        results.append(res)
        if new:
            searched += 1
            eta = (time.perf_counter() - t0) / searched * (len(keys) - d - 1)
            log.info("[grasp search] %d/%d %s cost %.3f -> %.3f (restart %d of %d)  ETA %.0fs", d + 1, len(keys), label,
                     res["cost_none"], res["cost"], k + 1, len(tries), eta)
    return results

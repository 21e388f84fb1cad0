"""Human hand -> Inspire retargeting and the tactile-constrained refinement (paper §3.2, §4.2).

Stage 1, kinematic (all frames jointly, Adam): minimise over the robot wrist pose (position, 6D
rotation) and the 12 joints (a sigmoid keeps each inside its limits)

    L = Σ_k w_k ||FK_k(q_t, W_t) - s·x_{t,k}||²      keypoint-to-link, tips weighted 25/20/10/7/5
      + λ_q Σ_t ||q_{t+1} - q_t||² + λ_p Σ_t ||p_{t+1} - p_t||²   temporal smoothness
      + λ_R Σ_t ||R_t - R_t^human||²                  wrist orientation prior

where the human keypoints x are scaled by ``s`` about the human wrist and the robot base starts at a
fixed offset from the human wrist (same axes: fingers +z, palm normal +x).

Stage 2, tactile-constrained (per contact interval = frames where a human fingertip is within
``contact_distance`` of the object surface AND that finger's measured force exceeds ``force_threshold``):
(a) pick the interval's most stable frame (most active fingers, least hand-object motion) and optimise
it with per-finger weights: active fingers' pads are pulled onto the surface (phi = -pad_squeeze),
inactive fingers are down-weighted and pushed off it; (b) express the refined fingertips in the object
frame, carry them along the interval with the object, and solve a warm-started temporal IK; frames
outside intervals keep stage 1. (c) Finally every frame is nudged out of residual penetration of the
object's signed distance field (steps (b) and (c) look up only the samples that can matter: :class:`~.surface._NearSet`).
With ``table_weight`` (opt-in; 0, the paper's, knows no table) (a)-(c) keep the hand above ``table_z``.

Opt-in (``segment_weight``, ``transfer_weight``; 0, the default, is the paper's pads-only refinement):
where the glove says the human presses with the palm or a proximal segment (the links of
:data:`~.kinematics.SEGMENT_LINKS`, found by :func:`~.grasp.human_contacts`), steps (a)-(c) attract that
Inspire link to the surface as they do a pressing pad, since most of the human's lift force sits off the
fingertips; ``transfer_weight`` pulls each pressing pad or link onto the surface point the human presses.
``edge_weight`` (opt-in) pushes the pressing pads' contacts off the object's sharp edges (faces meeting at
more than 30 degrees) by ``edge_margin``. ``opposition_weight`` (opt-in) pulls the thumb's pad in (a) and (b)
across the object from the fingers' (:mod:`.opposition`): a pinch, not an L.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass

import numpy as np
import torch

from ..sim import geometry as G
from .geometry import ObjectSDF
from .grasp import allowed_groups
from .kinematics import SEGMENT_LINKS, HandKinematics, keypoint_targets, matrix_to_rot6d, padded_index, rot6d_to_matrix
from .opposition import oppose, thumb_pull
from .surface import (below_table, edge_distance, near_set, object_frame, pad_points, penetration, sharp_edges,
                      surface_distances)

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RetargetConfig:
    keypoint_scale: float = 1.0
    wrist_offset: tuple[float, float, float] = (0.0, 0.0, -0.045)
    iters: int = 150
    lr: float = 0.02
    smooth_q: float = 1e-3
    smooth_p: float = 1.0
    rot_prior: float = 1e-3
    # a pressing finger is placed on the surface if the human fingertip is this close (m): the glove's finger
    # force includes the middle and proximal phalanges, so a pressing fingertip is often 1-4 cm off
    contact_distance: float = 0.04
    force_threshold: float = 0.3
    refine: bool = True
    refine_iters: int = 80
    anchor_weight: float = 25.0  # pull of the reference grasp's fingertips (object frame) during propagation
    propagation_fit: float = 0.5  # weight of the human keypoints during propagation (relative to stage 1)
    surface_weight: float = 30.0
    pad_squeeze: float = 0.0005
    inactive_weight: float = 0.3
    clearance: float = 0.004
    penetration_weight: float = 300.0
    penetration_iters: int = 160  # the full model's smooth fix converges by ~160 (at 40 pads stay mm off)
    segment_weight: float = 0.0  # attraction of pressing palm / proximal links, relative to the pads' (0: pads only)
    segment_threshold: float = 0.0  # N a palm / proximal glove region carries for its link to press (0: force_threshold)
    transfer_weight: float = 0.0  # pull of each pressing link onto the human's contact point, relative (0: none)
    segment_regions: tuple[str, ...] | None = None  # the glove regions of SEGMENT_LINKS whose links may press (None: all)
    edge_weight: float = 0.0  # push of pressing pads away from the object's sharp edges, relative to the pads' pull
    edge_margin: float = 0.01  # m, a pad contact this close to a sharp edge (>30 degrees) is pushed off it
    table_weight: float = 0.0  # keeps every hand sample above the table top (z = table_z), relative to penetration's
    table_z: float = 0.0  # m, the table top in the world frame (the scene's and the synthetic data's)
    opposition_weight: float = 0.0  # pull of the thumb's pad across the object from the fingers, relative (0: off)
    depth_gain: float = 0.04  # rad of flexion per N the human presses with, in the command reference (0: q_cmd = q)
    depth_max: float = 0.25  # rad, the largest commanded depth
    consistency_distance: float = 0.005
    smooth_fix: float = 1.0  # full model: temporal smoothness of the penetration fix (joints, wrist x100, rotation)
    collision_model: str = "full"  # full (every collision geom of the hand from the MuJoCo model; pad = distal
    #                                 link) | sparse (hand-placed finger points, pad = tip site - depth)
    # (the defaults here are conf/dataset/synthetic.yaml's ``retarget`` node; tests/test_config.py checks both)

    def __post_init__(self):
        if self.segment_regions is not None:  # refused at configuration, not in a retargeting worker
            allowed_groups(self.segment_regions)
            object.__setattr__(self, "segment_regions", tuple(self.segment_regions))

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class HandSolution:
    wrist_pos: np.ndarray  # [T, 3]
    wrist_quat: np.ndarray  # [T, 4] wxyz
    q: np.ndarray  # [T, 12] in HandKinematics.joint_names order
    tips: np.ndarray  # [T, 5, 3]
    bodies: np.ndarray  # [T, K, 3] keypoint-mapped frames


def _t(x):
    return torch.as_tensor(np.asarray(x), dtype=torch.float32)


class _Params(torch.nn.Module):
    def __init__(self, kin: HandKinematics, p0, r0, q0=None):
        super().__init__()
        n = p0.shape[0]
        self.kin = kin
        self.p0, self.r6_0 = p0, matrix_to_rot6d(r0)
        self.dp = torch.nn.Parameter(torch.zeros(n, 3))
        self.r6 = torch.nn.Parameter(self.r6_0.clone())
        if q0 is None:
            theta = torch.full((n, 12), -1.5)  # start near the open hand
        else:
            frac = ((q0 - kin.lower) / (kin.upper - kin.lower)).clamp(1e-4, 1 - 1e-4)
            theta = torch.log(frac / (1 - frac))
        self.theta = torch.nn.Parameter(theta)

    def q(self):
        return self.kin.lower + (self.kin.upper - self.kin.lower) * torch.sigmoid(self.theta)

    def pose(self):
        return self.p0 + self.dp, rot6d_to_matrix(self.r6)

    def points(self):
        p, r = self.pose()
        return self.kin.world_points(self.q(), p, r)


def _optimise(params: _Params, loss_fn, iters: int, lr: float):
    opt = torch.optim.Adam([{"params": [params.theta], "lr": lr * 5}, {"params": [params.r6], "lr": lr},
                            {"params": [params.dp], "lr": lr * 0.1}])
    loss = torch.zeros(())
    for _ in range(iters):
        opt.zero_grad()
        loss = loss_fn()
        loss.backward()
        opt.step()
    return float(loss.detach())


def _solution(params: _Params) -> HandSolution:
    with torch.no_grad():
        p, r = params.pose()
        kp, tips, _ = params.points()
        return HandSolution(p.numpy().astype(np.float64), G.from_matrix(r.numpy().astype(np.float64)),
                            params.q().numpy().astype(np.float64), tips.numpy(), kp.numpy())


def scaled_keypoints(keypoints: np.ndarray, wrist_pos: np.ndarray, scale: float) -> np.ndarray:
    return wrist_pos[:, None] + scale * (keypoints - wrist_pos[:, None])


def kinematic_retarget(kin: HandKinematics, keypoints, wrist_pos, wrist_quat, cfg: RetargetConfig) -> HandSolution:
    """Stage 1 over all frames jointly."""
    target = _t(keypoint_targets(scaled_keypoints(keypoints, wrist_pos, cfg.keypoint_scale)))
    r_h = _t(G.to_matrix(wrist_quat))
    p0 = _t(wrist_pos) + torch.einsum("tij,j->ti", r_h, _t(cfg.wrist_offset))
    params = _Params(kin, p0, r_h)
    w = kin.keypoint_weights

    def loss():
        kp, _, _ = params.points()
        q = params.q()
        p, r = params.pose()
        fit = (((kp - target) ** 2).sum(-1) * w).sum(-1).mean()
        smooth = cfg.smooth_q * ((q[1:] - q[:-1]) ** 2).sum(-1).mean() + cfg.smooth_p * ((p[1:] - p[:-1]) ** 2).sum(-1).mean()
        return fit + smooth + cfg.rot_prior * ((r - r_h) ** 2).sum((-1, -2)).mean()

    _optimise(params, loss, cfg.iters, cfg.lr)
    return _solution(params)


def contact_intervals(active: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs [a, b) of frames where any finger is in tactile contact."""
    any_c = active.any(1).astype(int)
    edges = np.flatnonzero(np.diff(np.r_[0, any_c, 0]))
    return list(zip(edges[::2], edges[1::2]))


def tactile_refine(kin: HandKinematics, stage1: HandSolution, keypoints, wrist_pos, active: np.ndarray,
                   sdf: ObjectSDF, obj_pos, obj_quat, cfg: RetargetConfig, human=None, force=None) -> HandSolution:
    """Stage 2: contact intervals -> reference grasp -> propagation -> penetration removal. ``active``
    [T, 5]: pressing fingers near the object; ``human`` (full model): :func:`~.grasp.human_contacts`'
    ([T, 12] pressing groups: the pads, then the links of :data:`~.kinematics.SEGMENT_LINKS`; [T, 12, 3]
    their contact points, object frame), or None (the pads alone); ``force`` [T, 5]: the human's finger
    forces (N), which weight the fingers for ``opposition_weight`` (None: equal weights)."""
    target = _t(keypoint_targets(scaled_keypoints(keypoints, wrist_pos, cfg.keypoint_scale)))
    o_pos, o_rot = _t(obj_pos), _t(G.to_matrix(obj_quat))
    w = kin.keypoint_weights.clone()
    q1 = _t(stage1.q)
    r1 = _t(G.to_matrix(stage1.wrist_quat))
    p1 = _t(stage1.wrist_pos)
    out = HandSolution(stage1.wrist_pos.copy(), stage1.wrist_quat.copy(), stage1.q.copy(), stage1.tips.copy(),
                       stage1.bodies.copy())
    tip_kp = [kin.keypoints.index(k) for k in (4, 8, 12, 16, 20)]
    use_seg = human is not None and kin.pad_index is not None and (cfg.segment_weight > 0 or cfg.transfer_weight > 0)
    press_all = _t(human[0]).float() if use_seg else torch.zeros(len(active), 0)
    seg_all = press_all[:, 5:]
    goal_all = _t(human[1]) if use_seg else None
    links = kin.group_index([g for g, _, _ in SEGMENT_LINKS]) if use_seg else None
    groups = None if links is None else padded_index([*kin.pad_index, *links])  # pads, then the links
    w_seg = cfg.surface_weight * 100 * cfg.segment_weight
    w_goal = cfg.surface_weight * 100 * cfg.transfer_weight
    w_table = cfg.penetration_weight * 100 * cfg.table_weight
    w_edge = cfg.surface_weight * 100 * cfg.edge_weight if kin.pad_index is not None else 0.0
    w_opp = cfg.surface_weight * 100 * cfg.opposition_weight if kin.pad_index is not None else 0.0
    edges = sharp_edges(sdf) if w_edge > 0 else None

    def on_edges(samples, surface, o_p, o_r, act):
        """Pressing pads' contacts within edge_margin of a sharp edge, squared depth into the margin [m²]."""
        if w_edge <= 0:
            return samples.new_zeros(())
        d = edge_distance(pad_points(kin, object_frame(samples, o_p, o_r), surface), *edges)
        return (act * torch.relu(cfg.edge_margin - d) ** 2).sum(-1).mean()

    def transfer(samples, o_p, o_r, press, goal):
        """Each pressing group's sample nearest the human's contact point, pulled onto it [m²]."""
        if not use_seg or cfg.transfer_weight <= 0:
            return samples.new_zeros(())
        local = object_frame(samples, o_p, o_r)[:, groups]  # [T, 12, P, 3]
        d2 = ((local - goal[:, :, None]) ** 2).sum(-1).amin(-1)
        return (press * d2).sum(-1).mean()

    def link_phi(surface):
        return surface[..., links].amin(-1) if use_seg else surface[..., :0]

    def keep(pads, segs):
        return pads if groups is None else torch.cat([pads, segs], -1)

    for a, b in contact_intervals(np.concatenate([active, seg_all.numpy() > 0], 1)):
        act, seg_ab, press_ab = torch.as_tensor(active[a:b]), seg_all[a:b], press_all[a:b]
        # (a) the reference frame: most pressing fingers and links, then the least fingertip motion in the
        # object frame
        tips_obj = object_frame(_t(stage1.tips[a:b]), o_pos[a:b], o_rot[a:b])
        motion = torch.zeros(b - a)
        if b - a > 1:
            motion[1:] = torch.linalg.norm(tips_obj[1:] - tips_obj[:-1], dim=-1).sum(-1)
            motion[0] = motion[1]
        score = (act.sum(1).float() + seg_ab.sum(1)) * 10.0 - motion * 100.0
        ref = a + int(torch.argmax(score))
        fw = torch.where(torch.as_tensor(active[ref]), torch.tensor(1.0), torch.tensor(cfg.inactive_weight))
        wk = w.clone()
        wk[tip_kp] = w[tip_kp] * fw
        prm = _Params(kin, p1[ref:ref + 1], r1[ref:ref + 1], q1[ref:ref + 1])
        act_ref, seg_ref = torch.as_tensor(active[ref:ref + 1]).float(), seg_all[ref:ref + 1]
        press_ref, goal_ref = press_all[ref:ref + 1], None if goal_all is None else goal_all[ref:ref + 1]

        def ref_loss():
            kp, tips, samples = prm.points()
            surface, phi = surface_distances(kin, sdf, tips, samples, o_pos[ref:ref + 1], o_rot[ref:ref + 1])
            fit = (((kp - target[ref:ref + 1]) ** 2).sum(-1) * wk).sum(-1).mean()
            attract = (act_ref * (phi + cfg.pad_squeeze) ** 2).sum()
            repel = ((1 - act_ref) * torch.relu(cfg.clearance - phi) ** 2).sum()
            pen = (torch.relu(-surface).pow(2).sum() if kin.pad_index is None  # sparse: no sample may enter
                   else penetration(kin, surface, phi, cfg.pad_squeeze).sum())
            segs = w_seg * (seg_ref * (link_phi(surface) + cfg.pad_squeeze) ** 2).sum()
            segs = segs + w_goal * transfer(samples, o_pos[ref:ref + 1], o_rot[ref:ref + 1], press_ref, goal_ref)
            extra = w_table * below_table(kin, samples, cfg.table_z).sum() if w_table > 0 else 0.0
            extra = extra + w_edge * on_edges(samples, surface, o_pos[ref:ref + 1], o_rot[ref:ref + 1], act_ref)
            return fit + cfg.surface_weight * 100 * (attract + repel) + cfg.penetration_weight * 100 * pen + segs + extra

        _optimise(prm, ref_loss, cfg.refine_iters, cfg.lr)
        across = None if w_opp <= 0 else oppose(  # the thumb's pad across the object from the fingers' (:mod:`.opposition`)
            kin, sdf, prm.points, ref_loss, lambda f: _optimise(prm, f, cfg.refine_iters, cfg.lr), o_pos[ref:ref + 1],
            o_rot[ref:ref + 1], active[ref], None if force is None else force[ref], w_opp)
        with torch.no_grad():
            _, tips_ref, _ = prm.points()
            anchor = object_frame(tips_ref, o_pos[ref:ref + 1], o_rot[ref:ref + 1])[0]  # [5, 3]
        # (b) carry the refined fingertips with the object over the interval; temporal IK
        seg = slice(a, b)
        prm_i = _Params(kin, p1[seg], r1[seg], q1[seg])
        goal = o_pos[seg][:, None] + torch.einsum("tij,nj->tni", o_rot[seg], anchor)
        act_i = act.float()
        near_i = near_set(kin, keep(act_i, seg_ab), groups)

        def prop_loss():
            kp, tips, samples = prm_i.points()
            q = prm_i.q()
            p, _ = prm_i.pose()
            fit = (((kp - target[seg]) ** 2).sum(-1) * w * cfg.propagation_fit).sum(-1).mean()
            follow = (act_i * ((tips - goal) ** 2).sum(-1)).sum(-1).mean() * cfg.anchor_weight
            surface, phi = surface_distances(kin, sdf, tips, samples, o_pos[seg], o_rot[seg], near_i)
            stick = (act_i * (phi + cfg.pad_squeeze) ** 2).sum(-1).mean() * cfg.surface_weight * 100
            stick = stick + w_seg * (seg_ab * (link_phi(surface) + cfg.pad_squeeze) ** 2).sum(-1).mean()
            stick = stick + w_goal * transfer(samples, o_pos[seg], o_rot[seg], press_ab,
                                              None if goal_all is None else goal_all[seg])
            smooth = (cfg.smooth_q * 10 * ((q[1:] - q[:-1]) ** 2).sum(-1).mean()
                      + cfg.smooth_p * ((p[1:] - p[:-1]) ** 2).sum(-1).mean())
            if kin.pad_index is not None:  # full model: the propagated grasp must not enter the object either
                stick = stick + cfg.penetration_weight * 100 * penetration(kin, surface, phi, cfg.pad_squeeze).mean()
            if w_table > 0:
                stick = stick + w_table * below_table(kin, samples, cfg.table_z).mean()
            stick = stick + w_edge * on_edges(samples, surface, o_pos[seg], o_rot[seg], act_i)
            if across is not None:  # the thumb stays across while it presses
                pull = thumb_pull(kin, object_frame(samples, o_pos[seg], o_rot[seg]), across)
                stick = stick + w_opp * (act_i[:, 0] * pull).mean()
            return fit + follow + stick + smooth

        _optimise(prm_i, prop_loss, cfg.refine_iters, cfg.lr)
        sol = _solution(prm_i)
        ramp = _edge_ramp(b - a, 4)[:, None]
        out.q[seg] = ramp * sol.q + (1 - ramp) * stage1.q[seg]
        out.wrist_pos[seg] = ramp * sol.wrist_pos + (1 - ramp) * stage1.wrist_pos[seg]
        out.wrist_quat[seg] = G.slerp(stage1.wrist_quat[seg], sol.wrist_quat, ramp[:, 0])
    # (c) residual penetration against the SDF, all frames
    prm = _Params(kin, _t(out.wrist_pos), _t(G.to_matrix(out.wrist_quat)), _t(out.q))
    q_ref = _t(out.q)
    act_all = _t(active).float()
    near = near_set(kin, keep(act_all, seg_all), groups)

    def pen_loss():
        _, tips, samples = prm.points()
        phi_s, phi_t = surface_distances(kin, sdf, tips, samples, o_pos, o_rot, near)
        pen = penetration(kin, phi_s, phi_t, cfg.pad_squeeze).mean()
        keep_q = ((prm.q() - q_ref) ** 2).sum(-1).mean() * 1e-3 + (prm.dp ** 2).sum(-1).mean() * 10.0
        stick = (act_all * (phi_t + cfg.pad_squeeze) ** 2).sum(-1).mean()
        stick = stick + cfg.segment_weight * (seg_all * (link_phi(phi_s) + cfg.pad_squeeze) ** 2).sum(-1).mean()
        loss = cfg.penetration_weight * 100 * pen + keep_q + cfg.surface_weight * 10 * stick
        if w_table > 0:
            loss = loss + w_table * below_table(kin, samples, cfg.table_z).mean()
        if kin.pad_index is not None:  # full model: larger corrections, kept smooth in time
            q, (p, r) = prm.q(), prm.pose()
            loss = loss + cfg.smooth_fix * (((q[1:] - q[:-1]) ** 2).sum(-1).mean() + 100 * ((p[1:] - p[:-1]) ** 2).sum(-1).mean()
                                            + ((r[1:] - r[:-1]) ** 2).sum((-1, -2)).mean())
        return loss

    _optimise(prm, pen_loss, cfg.penetration_iters, cfg.lr * 0.5)
    return _solution(prm)


def _edge_ramp(n: int, k: int) -> np.ndarray:
    r = np.ones(n)
    k = min(k, n // 2)
    if k > 0:
        r[:k] = np.linspace(0.5, 1.0, k, endpoint=False)
        r[n - k:] = np.linspace(1.0, 0.5, k)
    return r

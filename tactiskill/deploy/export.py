"""Export a trained policy's rollout for the real robot.

    python -m tactiskill.deploy export run=<run dir> sequence=<id> [out=<file.npz>]

Rolls the deterministic policy out in simulation from frame 0 on the sequence, retargets each hand's
12 simulated joints to the 6 actuators (:mod:`.retarget`), maps them to Inspire commands
(:mod:`.commands`) and writes the wrist trajectory as delta poses relative to the initial pose,
resampled to 100 Hz for an operational-space arm controller.

File format (``.npz``, written atomically; ``<file>.json`` repeats the metadata):
    commands          int16 [H, T, 6]   Inspire ANGLE_SET values, actuator order, 0 closed .. 1000 open
    command_rate_hz   float             control rate of ``commands`` (60)
    q6                float32 [H, T, 6] actuator joint angles (rad)
    wrist_delta_pos   float32 [H, T100, 3]  p_t - p_0 (m, world frame)
    wrist_delta_quat  float32 [H, T100, 4]  q_0^-1 ⊗ q_t (wxyz; rotation relative to the initial pose)
    wrist_rate_hz     float             100
    sides             str [H]           hand order (right, left)
    metadata          str               JSON: run, sequence, retargeting report per hand, steps, cause
Apply on the robot as p = p_anchor + Δp, q = q_anchor ⊗ Δq.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from .. import checkpoint as C
from ..sim import geometry as G
from ..io import atomic_path, atomic_write_text
from .commands import CommandMap
from .retarget import Retarget6Config, format_report, retarget_12_to_6

log = logging.getLogger(__name__)
WRIST_RATE = 100.0


def resample_pose(pos: np.ndarray, quat: np.ndarray, rate_in: float, rate_out: float):
    t_in = np.arange(len(pos)) / rate_in
    t_out = np.arange(0.0, t_in[-1] + 1e-9, 1.0 / rate_out)
    idx = np.clip(np.searchsorted(t_in, t_out, side="right") - 1, 0, len(pos) - 2 if len(pos) > 1 else 0)
    if len(pos) == 1:
        return np.repeat(pos, len(t_out), 0), np.repeat(quat, len(t_out), 0)
    w = ((t_out - t_in[idx]) * rate_in)[:, None]
    p = pos[idx] * (1 - w) + pos[idx + 1] * w
    q = G.slerp(quat[idx], quat[idx + 1], w[:, 0])
    return p, q


def delta_pose(pos: np.ndarray, quat: np.ndarray):
    dq = G.mul(np.broadcast_to(G.conj(quat[:1]), quat.shape), quat)
    return pos - pos[:1], dq


def export(run_dir: Path, sequence: str, out: Path | None = None, cmd_map: CommandMap | None = None,
           rcfg: Retarget6Config | None = None) -> Path:
    from ..envs.factory import make_env
    from ..evaluation.rollout import rollout
    from ..policies.actor import actor_from_export
    from ..policies.factory import build_policy, load_imitator

    exp = C.load_export(run_dir)
    cfg = OmegaConf.create(exp["config"])
    cfg.dataset.sequences = [sequence]
    cfg.dataset.split = None
    cfg.dataset.max_sequences = None
    env = make_env(cfg=cfg, eval_mode=True, per_demo=True)
    be = env.base_env
    policy, _, _ = build_policy(cfg, env, load_imitator(cfg), actor=actor_from_export(exp))
    ep = rollout(env, policy)[0]
    rate = 1.0 / (be.mj_model.opt.timestep * be.cfg.substeps)
    cmds, q6s, dps, dqs, reports = [], [], [], [], {}
    for hi, side in enumerate(be.sides):
        q12 = ep.qpos[:, be._finger_q[hi]]
        q6, rep = retarget_12_to_6(q12, side, joint_order=be.finger_joints, cfg=rcfg)
        cm = cmd_map if cmd_map is not None and cmd_map.side == side else CommandMap(side=side)
        cmds.append(cm.to_commands(q6))
        q6s.append(q6)
        p, q = ep.qpos[:, be._free_q[hi][:3]], ep.qpos[:, be._free_q[hi][3:]]
        p, q = resample_pose(p.astype(np.float64), G.normalize(q.astype(np.float64)), rate, WRIST_RATE)
        dp, dq = delta_pose(p, q)
        dps.append(dp)
        dqs.append(dq)
        reports[side] = rep
        log.debug("%s", format_report(side, rep))
    env.close()
    meta = {"run": str(run_dir), "sequence": sequence, "steps": ep.steps, "completed": ep.completed, "cause": ep.cause,
            "retarget": reports, "format": "tactiskill-deploy/1"}
    out = Path(out) if out else Path(run_dir) / "deploy" / f"{sequence}.npz"
    with atomic_path(out) as tmp, open(tmp, "wb") as fh:  # a file object: savez would append ".npz" to a path
        np.savez(fh, commands=np.stack(cmds).astype(np.int16), command_rate_hz=np.float64(rate),
                 q6=np.stack(q6s).astype(np.float32), wrist_delta_pos=np.stack(dps).astype(np.float32),
                 wrist_delta_quat=np.stack(dqs).astype(np.float32), wrist_rate_hz=np.float64(WRIST_RATE),
                 sides=np.array(be.sides), metadata=np.array(json.dumps(meta)))
    atomic_write_text(out.with_suffix(".json"), json.dumps(meta, indent=2))
    plot_export(out)
    return out


def plot_export(path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..sim.inspire import ACTUATOR_ORDER

    with np.load(path) as z:
        cmd, rate, dp, wr = z["commands"][0], float(z["command_rate_hz"]), z["wrist_delta_pos"][0], float(z["wrist_rate_hz"])
        dq = z["wrist_delta_quat"][0]
    fig, ax = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    t = np.arange(len(cmd)) / rate
    for k, name in enumerate(ACTUATOR_ORDER):
        ax[0].plot(t, cmd[:, k], label=name)
    ax[0].set_ylabel("command (0 closed, 1000 open)")
    ax[0].legend(ncol=3, fontsize=7)
    tw = np.arange(len(dp)) / wr
    for k, c in enumerate("xyz"):
        ax[1].plot(tw, dp[:, k] * 100, label=f"Δ{c}")
    ax[1].set_ylabel("wrist Δp (cm)")
    ax[1].legend(fontsize=7)
    ax[2].plot(tw, np.degrees(2 * np.arccos(np.clip(np.abs(dq[:, 0]), 0, 1))))
    ax[2].set_ylabel("wrist Δrot (deg)")
    ax[2].set_xlabel("time (s)")
    fig.suptitle(path.stem)
    png = path.with_suffix(".png")
    fig.savefig(png, dpi=90, bbox_inches="tight")
    plt.close(fig)
    return png

"""Visual reports of an evaluation: per-finger force curves (human vs simulated, with the contact
threshold and the safety limit), tactile heat maps over time, the per-finger contact-quality strip
(hovering / flush / penetration) and a side-by-side reference-vs-robot video, rendered offscreen with
MuJoCo (``MUJOCO_GL=egl`` headless).

Contact quality of a finger at a frame, from the simulated fingertip's signed distance d to its
object (SDF, negative inside) and the finger forces:
    penetration  d < -2 mm
    flush        f_sim > tau and d >= -2 mm (touching with force)
    hovering     f_human > tau but f_sim <= tau (the human touches, the robot does not)
    free         neither touches
"""

from __future__ import annotations

import logging
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402

from ..io import atomic_path  # noqa: E402
from ..sim import geometry as G  # noqa: E402
from ..sim.inspire import FINGERS  # noqa: E402

log = logging.getLogger(__name__)
QUALITY = ("free", "hovering", "flush", "penetration")
QUALITY_COLORS = ("#eeeeee", "#f4a582", "#4dac26", "#d7191c")
PENETRATION_M = 0.002


def contact_quality(tip_pos, obj_pos, obj_quat, mesh_path, f_sim, f_gt, tau: float) -> np.ndarray:
    """[T, 5] codes into ``QUALITY`` for one hand (see the module docstring)."""
    from ..retarget.geometry import object_sdf

    sdf = object_sdf(mesh_path)
    local = G.rotate(G.conj(obj_quat)[:, None, :], tip_pos - obj_pos[:, None, :])  # tips in the object frame
    d = sdf.numpy(local.reshape(-1, 3)).reshape(tip_pos.shape[:2])
    code = np.zeros(d.shape, dtype=int)
    code[(f_gt > tau) & (f_sim <= tau)] = 1
    code[(f_sim > tau) & (d >= -PENETRATION_M)] = 2
    code[d < -PENETRATION_M] = 3
    return code


def force_figure(ep_policy, ep_base, path: Path, tau: float, f_limit: float, rate: float = 60.0) -> Path:
    """Forces of hand 0 of one sequence: policy and base vs the human, heat maps and quality strips."""
    hp, hb = ep_policy.hands[0], (ep_base.hands[0] if ep_base is not None else None)
    t = np.arange(len(hp.f_gt)) / rate
    fig = plt.figure(figsize=(12, 13))
    gs = fig.add_gridspec(5 + 3 + 2, 1, height_ratios=[1] * 5 + [0.6] * 3 + [0.35] * 2, hspace=0.55)
    top = max(float(hp.f_gt.max()), float(hp.f_sim.max()), tau) * 1.15 + 0.1
    for i, finger in enumerate(FINGERS):
        ax = fig.add_subplot(gs[i])
        ax.plot(t, hp.f_gt[:, i], "k--", lw=1.2, label="human F (calibrated)")
        ax.plot(t, hp.f_sim[:, i], color="tab:blue", lw=1.2, label="policy F_sim")
        if hb is not None:
            tb = np.arange(len(hb.f_sim)) / rate
            ax.plot(tb, hb.f_sim[:, i], color="tab:gray", lw=1.0, alpha=0.8, label="base F_sim")
        ax.axhline(tau, color="tab:green", lw=0.8, ls=":", label=f"tau {tau} N")
        ax.plot(t, np.minimum(hp.f_gt[:, i] + 1.0, f_limit), color="tab:red", lw=0.6, alpha=0.5,
                label="safety limit min(F+1, F_max)")
        ax.set_ylim(0, top)
        ax.set_ylabel(f"{finger} [N]")
        if i == 0:
            ax.legend(ncol=5, fontsize=7, loc="upper right")
            ax.set_title(f"{ep_policy.sequence}: finger forces ({ep_policy.steps} steps, "
                         f"{'completed' if ep_policy.completed else 'failed: ' + ep_policy.cause})")
    vmax = top
    for j, (name, f) in enumerate((("human", hp.f_gt), ("policy", hp.f_sim)) + ((("base", hb.f_sim),) if hb else ())):
        ax = fig.add_subplot(gs[5 + j])
        ax.imshow(f.T, aspect="auto", cmap="magma", vmin=0, vmax=vmax, extent=[0, len(f) / rate, 4.5, -0.5])
        ax.set_yticks(range(5), FINGERS, fontsize=7)
        ax.set_ylabel(name, fontsize=8)
    cmap = ListedColormap(QUALITY_COLORS)
    for j, (name, ep) in enumerate((("policy", ep_policy), ("base", ep_base))):
        if ep is None:
            continue
        h = ep.hands[0]
        q = contact_quality(h.tip_pos, h.obj_pos, h.obj_quat, ep.meshes[0], h.f_sim, h.f_gt, tau)
        ax = fig.add_subplot(gs[8 + j])
        ax.imshow(q.T, aspect="auto", cmap=cmap, vmin=-0.5, vmax=3.5, interpolation="nearest",
                  extent=[0, len(q) / rate, 4.5, -0.5])
        ax.set_yticks(range(5), [f[0].upper() for f in FINGERS], fontsize=7)
        ax.set_ylabel(name, fontsize=8)
        frac = {QUALITY[k]: float((q == k).mean()) for k in range(4)}
        ax.set_title("contact quality: " + ", ".join(f"{k} {100 * v:.0f}%" for k, v in frac.items()), fontsize=8)
    ax.set_xlabel("time [s]")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in QUALITY_COLORS]
    fig.legend(handles, QUALITY, loc="lower center", ncol=4, fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90, bbox_inches="tight")
    plt.close(fig)
    return path


def render_video(model, ep, path: Path, size=(320, 240), fps: int = 30, rate: float = 60.0) -> np.ndarray:
    """Side-by-side video: reference (retargeted hand on the demo objects) | simulated robot."""
    import imageio.v2 as imageio
    import mujoco

    w, h = size
    renderer = mujoco.Renderer(model, h, w)
    data = mujoco.MjData(model)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance, cam.azimuth, cam.elevation = 0.55, 135.0, -25.0
    step = max(int(round(rate / fps)), 1)
    frames = []
    look = ep.hands[0].obj_pos_ref
    for t in range(0, len(ep.qpos), step):
        cam.lookat[:] = 0.5 * (look[t] + look[0])
        row = []
        for q in (ep.ref_qpos[t], ep.qpos[t]):
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, cam)
            row.append(renderer.render().copy())
        frames.append(np.concatenate([row[0], np.full((h, 4, 3), 255, np.uint8), row[1]], 1))
    renderer.close()
    frames = np.stack(frames)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")  # keeps .mp4: ffmpeg picks the container by it
    imageio.mimwrite(tmp, list(frames), fps=fps, macro_block_size=1)
    tmp.replace(path)
    return frames


def frame_strip(frames: np.ndarray, path: Path, count: int = 6, rate: float = 30.0) -> Path:
    """``count`` evenly spaced video frames (reference | robot each) stacked top to bottom, as one PNG,
    each labelled with its time."""
    idx = np.linspace(0, len(frames) - 1, min(count, len(frames))).round().astype(int)
    h, w = frames.shape[1:3]
    fig, axes = plt.subplots(len(idx), 1, figsize=(w / 80, len(idx) * h / 80 + 0.3), squeeze=False)
    for ax, i in zip(axes[:, 0], idx):
        ax.imshow(frames[i])
        ax.set_axis_off()
        ax.set_title(f"t = {i / rate:.2f} s   (reference | robot)", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=80, format="png")
    plt.close(fig)
    return path


def write_visuals(cfg, res: dict, out_dir: Path, video: bool = True) -> dict:
    """Force plots of every policy episode (with its base episode) and a video of the first one."""
    out = {"plots": [], "video": None, "frames": None}
    tau, f_limit = float(cfg.reward.tau), float(cfg.reward.f_max)
    eps = res.get("episodes", {})
    for (method, split), episodes in eps.items():
        if method != "policy":
            continue
        base = {e.sequence: e for e in eps.get(("base", split), [])}
        for ep in episodes:
            p = force_figure(ep, base.get(ep.sequence), out_dir / "plots" / f"forces_{split}_{ep.sequence}.png", tau, f_limit)
            out["plots"].append(p)
    if video and eps:
        (method, split), episodes = next(iter(eps.items()))
        model = res["models"][split]
        ep = episodes[0]
        try:
            out["frames"] = render_video(model, ep, out_dir / f"video_{split}_{ep.sequence}.mp4")
            out["video"] = out_dir / f"video_{split}_{ep.sequence}.mp4"
            out["strip"] = frame_strip(out["frames"], out_dir / f"frames_{split}_{ep.sequence}.png")
        except Exception as e:  # no GL context: the metrics and plots stand without the video
            log.warning("video not rendered (%s: %s); set MUJOCO_GL=egl or osmesa for headless rendering",
                        type(e).__name__, e)
    return out

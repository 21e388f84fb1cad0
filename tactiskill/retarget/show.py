"""Render a processed demonstration: the retargeted Inspire hand(s) posed kinematically with the
object, and the (scaled) human keypoints overlaid as small spheres (red: fingertips), at a few
instants. Headless through ``mujoco.Renderer`` (``MUJOCO_GL=egl``)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from ..data.dataset import TactiDexDataset
from ..sim.objects import ObjectSpec
from ..sim.scene import HAND_PREFIX, SceneConfig, build_scene
from .process import ProcessedDemo


def render_overlay(demo: ProcessedDemo, ds: TactiDexDataset, path: Path, frames=None, size=(400, 400)) -> Path:
    """The demo's objects as the dataset's manifest has them (mesh at its scale), the hands posed from the
    reference at ``frames`` (default: four instants), side by side in one PNG at ``path``."""
    sides = tuple(demo.hands)
    objs = [ObjectSpec(n, ds.object_mesh(n), mass=o.mass, free=True) for n, o in demo.objects.items()]
    model = build_scene(SceneConfig(hands=sides, objects=objs)).compile()
    data = mujoco.MjData(model)
    frames = frames if frames is not None else np.linspace(0, demo.num_frames - 1, 4).astype(int)
    renderer = mujoco.Renderer(model, size[1], size[0])
    images = []
    for k in frames:
        for side, h in demo.hands.items():
            p = HAND_PREFIX[side]
            adr = model.joint(f"{p}wrist_free").qposadr[0]
            data.qpos[adr:adr + 7] = np.r_[h.wrist_pos[k], h.wrist_quat[k]]
            for j, name in enumerate(demo.joint_names):
                data.qpos[model.joint(p + name).qposadr[0]] = h.q[k, j]
        for name, o in demo.objects.items():
            adr = model.joint(f"{name}_free").qposadr[0]
            data.qpos[adr:adr + 7] = np.r_[o.pos[k], o.quat[k]]
        mujoco.mj_kinematics(model, data)
        center = np.mean([h.tips[k].mean(0) for h in demo.hands.values()], axis=0)
        cam = mujoco.MjvCamera()
        cam.lookat, cam.distance, cam.azimuth, cam.elevation = center, 0.42, 140.0, -30.0
        renderer.update_scene(data, cam)
        scn = renderer.scene
        for h in demo.hands.values():
            for pt in h.human_tips[k]:
                if scn.ngeom >= scn.maxgeom:
                    break
                g = scn.geoms[scn.ngeom]
                mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_SPHERE, np.array([0.005, 0, 0]), pt, np.eye(3).ravel(),
                                    np.array([1.0, 0.1, 0.1, 0.9], dtype=np.float32))
                scn.ngeom += 1
        images.append(renderer.render())
    renderer.close()
    import imageio.v2 as imageio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    imageio.imwrite(path, np.concatenate(images, 1))
    return path

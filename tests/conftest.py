"""Shared fixtures: a small, valid TactiDex-format dataset written by the format's own writers."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering (as the Makefile sets it)

import tactiskill  # noqa: F401  (first: it pins numpy's and torch's CPU kernels before they load, as in a run)
import numpy as np
import pytest
import trimesh

from tactiskill.sim import geometry as G
from tactiskill.data import layout as L
from tactiskill.data.calibration import CalibrationRecords
from tactiskill.data.format import (
    Annotations,
    HandStream,
    ObjectTrack,
    Sequence,
    write_calibration_records,
    write_manifest,
    write_sequence,
)
from tactiskill.data.glove import GloveModel, press_protocol

# Hydra overrides for a cheap retargeting (few optimiser iterations) on the small test datasets
# joint -> finger layout of one hand's 12 finger joints (names only carry the finger)
JOINTS = ["thumb_yaw", "thumb_pitch", "thumb_a", "thumb_b", "index_a", "index_b", "middle_a", "middle_b",
          "ring_a", "ring_b", "pinky_a", "pinky_b"]
CHEAP = ["dataset.retarget.iters=40", "dataset.retarget.refine_iters=15", "dataset.retarget.penetration_iters=10"]



def joint_finger():
    import torch

    from tactiskill.sim.inspire import FINGERS

    return torch.tensor([FINGERS.index(n.split("_")[0]) for n in JOINTS])


def env_cfg(synth_root, robot, *extra):
    """A composed config over the test dataset: two sequences of both splits, cheap retargeting."""
    from tactiskill.config import compose_config

    return compose_config([f"dataset.root={synth_root}", "dataset.split=null", "dataset.max_sequences=2",
                           f"robot={robot}", *CHEAP, *extra])


def finger_forces_to_taxels(f: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Spread finger forces [K, 5] over each finger's taxels, concentrated on 2-3 tip taxels."""
    out = np.zeros((len(f), L.NUM_CELLS))
    for i, name in enumerate(L.FINGERS):
        idx = L.finger_taxels(name, ("tip",))[rng.permutation(6)[:3]]
        w = rng.dirichlet(np.ones(3) * 2.0)
        out[:, idx] = f[:, i:i + 1] * w
    return out


def make_sequence(seq_id="seq0", sides=("right",), seconds=3.0, rng=None, gloves=None, obj="box"):
    rng = rng or np.random.default_rng(0)
    t = np.arange(int(seconds * 120)) / 120.0 + 0.013
    hands = {}
    forces = {}
    for side in sides:
        kp = (rng.normal(0, 0.05, (1, 21, 3)) + 0.002 * np.cumsum(rng.normal(0, 1, (len(t), 21, 3)), 0)).astype(np.float32)
        axis = rng.normal(size=3)
        quat = G.from_axis_angle(np.broadcast_to(axis, (len(t), 3)), 0.5 * np.sin(t))
        tt = np.cumsum(np.full(int(seconds * 17) - 1, 1 / 17.0) + rng.uniform(-0.004, 0.004, int(seconds * 17) - 1))
        f = np.zeros((len(tt), 5))
        on = (tt > 1.0) & (tt < 2.2)
        f[on] = rng.uniform(0.5, 4.0, 5)
        forces[side] = f
        glove = gloves[side] if gloves else GloveModel.sample(L.NUM_CELLS, rng)
        adc = glove.simulate(finger_forces_to_taxels(f, rng), 1 / 17.0, rng)
        hands[side] = HandStream(kp, np.cumsum(rng.normal(0, 1e-3, (len(t), 3)), 0), quat, tt, adc, f"glove_{side}")
    objects = {obj: ObjectTrack(np.c_[0.001 * np.arange(len(t)), np.zeros(len(t)), np.full(len(t), 0.05)],
                                np.tile([1.0, 0, 0, 0], (len(t), 1)))}
    side_code = {("right",): "RH", ("left",): "LH", ("right", "left"): "BiH"}[tuple(sides)]
    ann = Annotations("pick_place", side_code, "pick up the box",
                      [("approach", 0.0, 1.0), ("grasp", 1.0, 1.2), ("manipulate", 1.2, 2.2), ("release", 2.2, 2.6)])
    debug = {f"{s}/finger_force": forces[s] for s in sides}
    return Sequence(seq_id, t, hands, objects, ann, "s01", 1.0, debug=debug)


@pytest.fixture(scope="session")
def synth_root(tmp_path_factory):
    """A small synthetic TactiDex dataset (8 accepted sequences, seed 3), shared by the session."""
    from tactiskill.data.synthetic.generate import generate_synthetic

    root = tmp_path_factory.mktemp("synth")
    stats = generate_synthetic(root, 8, seed=3, workers=2, quiet=True)
    print("generation stats:", stats)
    assert stats["accepted"] == 8
    return root


@pytest.fixture(scope="session", autouse=True)
def _isolated_cache(tmp_path_factory):
    """Processed demos and SDFs go to a per-session cache; the packaged grasp table is still used."""
    import os

    old = os.environ.get("TACTISKILL_CACHE")
    os.environ["TACTISKILL_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    yield
    if old is None:
        os.environ.pop("TACTISKILL_CACHE", None)
    else:
        os.environ["TACTISKILL_CACHE"] = old


@pytest.fixture(scope="session")
def _dataset_template(tmp_path_factory):
    """A tiny hand-made TactiDex root (3 sequences: RH, LH, BiH), built once; tests get a copy."""
    rng = np.random.default_rng(1)
    root = tmp_path_factory.mktemp("template") / "tactidex"
    gloves = {s: GloveModel.sample(L.NUM_CELLS, rng) for s in ("right", "left")}
    (root / "objects").mkdir(parents=True)
    trimesh.creation.box([0.05, 0.05, 0.05]).export(root / "objects" / "box.obj")
    cals = {}
    for side, g in gloves.items():
        t, f, a = press_protocol(g, L.PRESSURE, rng)
        write_calibration_records(root / "calibration" / f"glove_{side}.h5", CalibrationRecords(f"glove_{side}", t, f, a))
        cals[f"glove_{side}"] = f"calibration/glove_{side}.h5"
    entries = []
    for i, sides in enumerate([("right",), ("left",), ("right", "left")]):
        seq = make_sequence(f"seq{i}", sides, rng=rng, gloves=gloves)
        write_sequence(root / "sequences" / f"seq{i}.h5", seq)
        entries.append({"id": f"seq{i}", "file": f"sequences/seq{i}.h5", "split": "eval" if i == 2 else "train",
                        "side": seq.annotations.side, "task": "pick_place", "objects": ["box"], "subject": "s01"})
    write_manifest(root, {"name": "test", "sequences": entries, "calibrations": cals,
                          "objects": {"box": {"mesh": "objects/box.obj", "mass": 0.1, "scale": 1.0}},
                          "subjects": {"s01": {"hand_scale": 1.0}}})
    return root


@pytest.fixture
def dataset_root(_dataset_template, tmp_path):
    """A fresh copy of the tiny dataset, free to corrupt."""
    import shutil

    return Path(shutil.copytree(_dataset_template, tmp_path / "tactidex"))

"""The tracking env's settings (``conf/env/*.yaml`` mirrors :class:`EnvConfig`) and its fixed tables."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..sim.inspire import FINGERS
from ..sim.scene import WristServo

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
    contact_threshold: float = 0.3
    finger_segments: tuple = ("tip", "middle", "proximal")
    garage: tuple = (3.0, 0.0, 0.0)
    max_linvel: float = 20.0  # m/s; faster wrists or objects end the episode as a physics failure
    max_angvel: float = 200.0  # rad/s
    hand_only: bool = False  # stage 1: every object stays parked; hand tracking only
    gravity_curriculum_steps: float = 1920.0  # env steps of gravity 0 -> 1 in training (0: full gravity)
    friction_scale_start: float = 3.0  # object friction x this at the start of training, -> 1 ...
    friction_curriculum_steps: float = 1920.0  # ... linearly over these env steps (0: no relaxation)
    finger_force_limit: tuple | None = None  # N per finger (thumb..pinky), the real hand's FORCE_SET; None: none
    force_set_gain: float = 0.005  # rad of pull-back per N above the limit and step (FORCE_SET's loop)
    object_friction: float | None = None  # sliding friction of every object (None: each its manifest's, else 1.0)
    backend: str = "mujoco"  # mujoco: mujoco.rollout on CPU threads | warp: MuJoCo Warp (.[gpu])
    warp_device: str = "cpu"  # the Warp device of backend=warp: cuda:0 | cpu
    warp_nconmax: int | None = 128  # backend=warp: contacts per world (more: the world is flagged bad; None: MuJoCo Warp's)
    warp_njmax: int | None = 512  # backend=warp: constraint rows per world (likewise)
    wrist: WristServo = field(default_factory=WristServo)

    def __post_init__(self):
        lim = self.finger_force_limit
        if lim is not None and (len(lim) != 5 or not all(float(v) > 0 for v in lim) or not self.force_set_gain > 0):
            raise ValueError(f"env.finger_force_limit must be 5 forces > 0 (N; thumb..pinky) with env.force_set_gain > 0, "
                             f"got {lim} and {self.force_set_gain}")

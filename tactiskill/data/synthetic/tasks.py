"""Task scripts: which objects, where they start, and the wrist/finger program of each task.

Single hand: pick_place, lift_inspect, shake, press, tilt_pour, slide. Bimanual: carry, handover,
lid_on_pot. Every program is approach -> grasp -> manipulate -> release (phase annotations); the
checker of :mod:`.checks` rejects a demonstration whose object is never grasped, dropped or slips.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...sim import geometry as G
from .grasps import GRASP_S, Grasp, find_grasp, grasp_center, grasp_rotation, grip_force
from .objects import DATA_VERSION, CatalogObject, catalog
from .script import Program, Segment

SINGLE_TASKS = ("pick_place", "lift_inspect", "shake", "press", "tilt_pour", "slide")
BIMANUAL_TASKS = ("carry", "handover", "lid_on_pot")
TASK_OBJECTS = {
    "pick_place": ("cube", "long_box", "can", "slim_cylinder", "ball", "mug", "bottle", "egg", "plate", "bowl",
                   "mallet", "stamp", "cone", "small_ball", "lid", "pot"),
    "lift_inspect": ("cube", "can", "mug", "bottle", "ball", "egg", "mallet", "cone"),
    "shake": ("can", "bottle", "slim_cylinder", "cube", "small_ball"),
    "press": ("cube", "long_box", "can", "plate", "bowl", "pot"),
    "tilt_pour": ("mug", "bottle", "can", "cone", "slim_cylinder", "stamp"),
    "slide": ("cube", "long_box", "can", "plate", "bowl"),
    "carry": ("big_box",),
    "handover": ("cube", "can", "slim_cylinder", "ball"),
    "lid_on_pot": ("lid",),
}
DESCRIPTIONS = {
    "pick_place": "pick up the {o} and place it {d} cm to the {w}",
    "lift_inspect": "lift the {o}, turn it to inspect it, and put it back",
    "shake": "pick up the {o} and shake it",
    "press": "press down on the {o} with the index finger",
    "tilt_pour": "lift the {o} and tilt it as if pouring, then set it down",
    "slide": "slide the {o} {d} cm across the table",
    "carry": "carry the {o} with both hands",
    "handover": "pass the {o} from the right hand to the left hand",
    "lid_on_pot": "hold the pot with the left hand and put the lid on it with the right",
}


@dataclass
class TaskPlan:
    task: str
    sides: tuple[str, ...]
    objects: list  # (CatalogObject, pos, quat)
    hand_init: dict
    program: Program
    grasping: dict  # phase-independent: side -> object name it should hold during manipulate
    lift: float
    description: str
    lifted: tuple = ()  # objects that must leave the table (default: every held object when lift > 0)

    def must_lift(self) -> set:
        return set(self.lifted) if self.lifted else (set(self.grasping.values()) if self.lift > 0 else set())


def _pose_mul(p_a, q_a, p_b, q_b):
    return p_a + G.rotate(q_a, p_b), G.mul(q_a, q_b)


def wrist_for(grasp: Grasp, side: str, scale: float, obj: CatalogObject, obj_pos, obj_quat):
    """World wrist pose of ``grasp`` for an object at (obj_pos, obj_quat)."""
    center = grasp_center(obj)
    p, q = grasp.wrist(side, center, scale)
    return _pose_mul(np.asarray(obj_pos, float), np.asarray(obj_quat, float), p, q)


def _fdes(obj: CatalogObject, grasp: Grasp, rng) -> np.ndarray:
    base = grip_force(obj.mass) * rng.uniform(0.9, 1.25)
    return np.array([2 * base, base, base, 0.7 * base, 0.5 * base]) * np.array(grasp.digits)


def _approach_segments(side, grasp, wrist, hold_open=0.3):
    approach_dir = grasp_rotation(grasp.kind, grasp.yaw, side)[:, 0]
    p, q = wrist
    pre = (p - 0.06 * approach_dir + np.array([0.0, 0.0, 0.02]), q)
    return [Segment("approach", 0.6, wrist={side: pre}, fingers={side: "open"}),
            Segment("approach", 0.5, wrist={side: (p, q)}, fingers={side: "open"}),
            Segment("approach", 0.15, fingers={side: "open"})], pre


def plan(task: str, rng: np.random.Generator, scale: float, side: str = "right", variant: int | None = None,
         version: int = DATA_VERSION) -> TaskPlan:
    """Plan one demonstration with the objects of data ``version``; ``variant`` picks the task's object
    round-robin (else at random)."""
    if task not in SINGLE_TASKS + BIMANUAL_TASKS:
        raise ValueError(f"unknown task {task!r}; choose one of {SINGLE_TASKS + BIMANUAL_TASKS}")
    choices = TASK_OBJECTS[task]
    name = choices[variant % len(choices)] if variant is not None else str(rng.choice(choices))
    cat = catalog(version)
    if task in SINGLE_TASKS:
        return _plan_single(task, rng, scale, side, name, cat, version)
    if task == "handover":
        return _plan_handover(rng, scale, name, cat, version)
    return {"carry": _plan_carry, "lid_on_pot": _plan_lid}[task](rng, scale, cat, version)


def _rand_yaw(rng):
    return G.from_axis_angle(np.array([0.0, 0.0, 1.0]), rng.uniform(-0.4, 0.4))


def _plan_single(task, rng, scale, side, name, cat, version):
    obj = cat[name]
    y0 = -0.12 if side == "right" else 0.12
    opos = np.array([rng.uniform(-0.03, 0.03), y0 + rng.uniform(-0.03, 0.03), 0.0])
    oquat = _rand_yaw(rng)
    if task == "press":
        return _plan_press(name, opos, oquat, rng, scale, side, cat)
    grasp = find_grasp(name, side, scale, version)
    if grasp is None:
        raise LookupError(f"no physically valid grasp found for {name} ({side}, scale {scale:.2f})")
    wrist = wrist_for(grasp, side, scale, obj, opos, oquat)
    p, q = wrist
    segs, pre = _approach_segments(side, grasp, wrist)
    fd = _fdes(obj, grasp, rng) * {"shake": 1.4, "lift_inspect": 1.4, "tilt_pour": 1.7}.get(task, 1.0)
    segs.append(Segment("grasp", GRASP_S, fingers={side: "close"}))
    up = np.array([0.0, 0.0, rng.uniform(0.08, 0.13)])
    desc_kw = {"o": name.replace("_", " ")}
    lift = up[2]
    if task == "pick_place":
        d = rng.uniform(0.08, 0.16) * np.array([0.0, -1.0 if side == "right" else 1.0, 0.0]) + [rng.uniform(-0.05, 0.05), 0, 0]
        segs += [Segment("manipulate", 0.8, wrist={side: (p + up, q)}),
                 Segment("manipulate", 1.2, wrist={side: (p + up + d, q)}),
                 Segment("manipulate", 0.8, wrist={side: (p + d + [0, 0, 0.004], q)})]
        end = (p + d, q)
        desc_kw.update(d=int(round(100 * np.linalg.norm(d))), w="side" if abs(d[1]) > abs(d[0]) else "front")
    elif task == "lift_inspect":
        a = rng.uniform(0.4, 0.8) * rng.choice([-1, 1])
        qr = G.mul(G.from_axis_angle(np.array([0.0, 0.0, 1.0]), a), q)
        qt = G.mul(G.from_axis_angle(np.array([1.0, 0.0, 0.0]), 0.3 * rng.choice([-1, 1])), qr)
        segs += [Segment("manipulate", 0.8, wrist={side: (p + up, q)}),
                 Segment("manipulate", 1.0, wrist={side: (p + up, qr)}),
                 Segment("manipulate", 0.8, wrist={side: (p + up, qt)}),
                 Segment("manipulate", 1.0, wrist={side: (p + up, q)}),
                 Segment("manipulate", 0.8, wrist={side: (p + [0, 0, 0.004], q)})]
        end = (p, q)
    elif task == "shake":
        f_hz, amp = rng.uniform(1.5, 2.5), rng.uniform(0.01, 0.02)
        axis = np.array([0.0, 1.0, 0.0]) if rng.random() < 0.5 else np.array([0.0, 0.0, 1.0])
        wob = {side: lambda t: amp * np.sin(2 * np.pi * f_hz * t) * axis}
        segs += [Segment("manipulate", 0.8, wrist={side: (p + up, q)}),
                 Segment("manipulate", 1.6, wobble=wob),
                 Segment("manipulate", 0.8, wrist={side: (p + [0, 0, 0.004], q)})]
        end = (p, q)
    elif task == "tilt_pour":
        ax = np.array([1.0, 0.0, 0.0]) if side == "right" else np.array([-1.0, 0.0, 0.0])
        tilt = G.from_axis_angle(ax, rng.uniform(0.3, 0.6))
        qt = G.mul(tilt, q)
        c = np.asarray(opos) + G.rotate(np.asarray(oquat), grasp_center(obj)) + up  # tilt about the object
        pt = c + G.rotate(tilt, p + up - c)
        segs += [Segment("manipulate", 0.8, wrist={side: (p + up, q)}),
                 Segment("manipulate", 1.4, wrist={side: (pt, qt)}),
                 Segment("manipulate", 0.6, wrist={side: (pt, qt)}),
                 Segment("manipulate", 1.4, wrist={side: (p + up, q)}),
                 Segment("manipulate", 0.8, wrist={side: (p + [0, 0, 0.004], q)})]
        end = (p, q)
    elif task == "slide":
        d = rng.uniform(0.08, 0.15) * np.array([1.0, 0.0, 0.0]) * rng.choice([-1, 1])
        segs += [Segment("manipulate", 1.5, wrist={side: (p + d + [0, 0, 0.003], q)})]
        end = (p + d, q)
        desc_kw.update(d=int(round(100 * np.linalg.norm(d))))
        lift = 0.0
    else:
        raise ValueError(f"unknown task {task!r}")
    back = grasp_rotation(grasp.kind, grasp.yaw, side)[:, 0]
    segs += [Segment("release", 0.6, fingers={side: "open"}),
             Segment("release", 0.6, wrist={side: (end[0] - 0.06 * back + [0, 0, 0.05], end[1])}, fingers={side: "open"})]
    start = (pre[0] + np.array([0.0, 0.0, 0.05]), pre[1])
    return TaskPlan(task, (side,), [(obj, tuple(opos), tuple(oquat))], {side: start},
                    Program(segs, {side: fd}, {side: grasp.digits}), {side: name}, lift,
                    DESCRIPTIONS[task].format(**desc_kw))


def _plan_press(name, opos, oquat, rng, scale, side, cat):
    obj = cat[name]
    r = grasp_rotation("top", rng.uniform(-0.3, 0.3), side)
    q = G.from_matrix(r)
    # put the extended index tip (hand frame ~(0.01, 0.028, 0.175)) over the object's top centre
    tip = np.array([0.012, 0.028 * (1 if side == "right" else -1), 0.172]) * scale
    top = opos + np.array([0.0, 0.0, obj.height])
    p = top - r @ tip + np.array([0.0, 0.0, 0.012])
    f = rng.uniform(2.5, 6.0)
    fd = np.array([0.0, f, 0.0, 0.0, 0.0])
    segs = [Segment("approach", 0.8, wrist={side: (p + [0, 0, 0.03], q)}, fingers={side: "point"}),
            Segment("approach", 0.5, wrist={side: (p, q)}, fingers={side: "point"}),
            Segment("grasp", 0.6, fingers={side: "press"}),
            Segment("manipulate", 1.5, fingers={side: "press"}),
            Segment("release", 0.8, wrist={side: (p + [0, 0, 0.06], q)}, fingers={side: "open"})]
    digits = (False, True, False, False, False)
    return TaskPlan("press", (side,), [(obj, tuple(opos), tuple(oquat))], {side: (p + [0, 0, 0.1], q)},
                    Program(segs, {side: fd}, {side: digits}), {}, 0.0,
                    DESCRIPTIONS["press"].format(o=name.replace("_", " ")))


def _plan_carry(rng, scale, cat, version):
    obj = cat["big_box"]
    opos = np.array([rng.uniform(-0.02, 0.02), rng.uniform(-0.02, 0.02), 0.0])
    half_y = 0.11
    wrists, digits, fd = {}, {}, {}
    pres = {}
    squeeze = rng.uniform(0.006, 0.01)
    for side in ("right", "left"):
        sgn = -1.0 if side == "right" else 1.0  # right hand on the -y face, palm toward +y
        g = Grasp("side", np.pi / 2 if side == "right" else -np.pi / 2, (0.0, 0.0, 0.06), (True,) * 5)
        r = grasp_rotation(g.kind, g.yaw, side)
        center = opos + np.array([0.0, sgn * (half_y + 0.013 * scale - squeeze), 0.05])
        p = center - r @ (np.array([0.0, 0.0, 0.065]) * scale) * np.array([1, 1, 1])
        q = G.from_matrix(r)
        wrists[side] = (p, q)
        pres[side] = (p - 0.06 * r[:, 0], q)
        digits[side] = (False,) * 5
        fd[side] = np.zeros(5)
    up = np.array([0.0, 0.0, rng.uniform(0.08, 0.12)])
    d = np.array([rng.uniform(-0.1, 0.1), 0.0, 0.0])
    segs = [Segment("approach", 0.8, wrist={s: pres[s] for s in wrists}, fingers={s: "open" for s in wrists}),
            Segment("approach", 0.6, wrist=dict(wrists)),
            Segment("grasp", 0.6),
            Segment("manipulate", 1.0, wrist={s: (wrists[s][0] + up, wrists[s][1]) for s in wrists}),
            Segment("manipulate", 1.2, wrist={s: (wrists[s][0] + up + d, wrists[s][1]) for s in wrists}),
            Segment("manipulate", 1.0, wrist={s: (wrists[s][0] + d + [0, 0, 0.004], wrists[s][1]) for s in wrists}),
            Segment("release", 0.8, wrist={s: (pres[s][0] + d + [0, 0, 0.03], pres[s][1]) for s in wrists},
                    fingers={s: "open" for s in wrists})]
    init = {s: (pres[s][0] + [0, 0, 0.1], pres[s][1]) for s in wrists}
    return TaskPlan("carry", ("right", "left"), [(obj, tuple(opos), (1.0, 0.0, 0.0, 0.0))], init,
                    Program(segs, fd, digits, rest_closure=0.3), {"right": "big_box", "left": "big_box"},
                    float(up[2]), DESCRIPTIONS["carry"].format(o="big box"))


def _plan_handover(rng, scale, name, cat, version):
    obj = cat[name]
    opos = np.array([rng.uniform(-0.02, 0.02), -0.14, 0.0])
    oquat = (1.0, 0.0, 0.0, 0.0)
    gr = find_grasp(name, "right", scale, version)
    gl = find_grasp(name, "left", scale, version)
    if gr is None or gl is None:
        raise LookupError(f"no physically valid grasp for handover of {name}")
    wr = wrist_for(gr, "right", scale, obj, opos, oquat)
    mid = np.array([0.0, 0.0, 0.16])
    obj_mid = opos * np.array([1, 0, 0]) + mid
    wr_mid = (wr[0] - opos + obj_mid, wr[1])
    wl_mid = wrist_for(gl, "left", scale, obj, obj_mid, oquat)
    # the left hand grasps from the other side: rotate its grasp about z by pi
    flip = G.from_axis_angle(np.array([0.0, 0.0, 1.0]), np.pi)
    wl_mid = (obj_mid + G.rotate(flip, wl_mid[0] - obj_mid), G.mul(flip, wl_mid[1]))
    place = obj_mid + np.array([0.0, 0.14, -0.16])
    wl_place = (wl_mid[0] - obj_mid + place + [0, 0, 0.004], wl_mid[1])
    dr = grasp_rotation(gr.kind, gr.yaw, "right")[:, 0]
    dl = G.to_matrix(wl_mid[1])[:, 0]
    fd = {"right": _fdes(obj, gr, rng), "left": _fdes(obj, gl, rng)}
    segs = [Segment("approach", 0.7, wrist={"right": (wr[0] - 0.06 * dr + [0, 0, 0.02], wr[1])},
                    fingers={"right": "open", "left": "open"}),
            Segment("approach", 0.5, wrist={"right": wr}, fingers={"right": "open", "left": "open"}),
            Segment("grasp", GRASP_S, fingers={"right": "close", "left": "open"}),
            Segment("manipulate", 1.2, wrist={"right": wr_mid, "left": (wl_mid[0] - 0.07 * dl, wl_mid[1])},
                    fingers={"right": "hold", "left": "open"}),
            Segment("manipulate", 0.6, wrist={"left": lambda sim: _left_on_object(sim, gl, scale, obj, flip)},
                    fingers={"right": "hold", "left": "open"}),
            Segment("manipulate", 0.9, fingers={"right": "hold", "left": "close"}),
            Segment("manipulate", 0.6, fingers={"right": "open", "left": "hold"}),
            Segment("manipulate", 0.6, wrist={"right": (wr_mid[0] - 0.07 * dr + [0, -0.03, 0.0], wr_mid[1])},
                    fingers={"right": "open", "left": "hold"}),
            Segment("manipulate", 1.2, wrist={"left": wl_place}, fingers={"right": "open", "left": "hold"}),
            Segment("release", 0.6, fingers={"right": "open", "left": "open"}),
            Segment("release", 0.6, wrist={"left": (wl_place[0] - 0.06 * dl + [0, 0, 0.05], wl_place[1])},
                    fingers={"right": "open", "left": "open"})]
    init = {"right": (wr[0] - 0.1 * dr + [0, 0, 0.12], wr[1]),
            "left": (wl_mid[0] - 0.12 * dl + [0, 0.05, 0.0], wl_mid[1])}
    return TaskPlan("handover", ("right", "left"), [(obj, tuple(opos), oquat)], init,
                    Program(segs, fd, {"right": gr.digits, "left": gl.digits}), {"right": name, "left": name}, 0.16,
                    DESCRIPTIONS["handover"].format(o=name.replace("_", " ")))


def _left_on_object(sim, gl, scale, obj, flip):
    """Left-hand grasp pose on the object where it is now (its yaw only), from the far side."""
    pos, quat = sim.obj_pose(obj.name)
    yaw = np.arctan2(*G.rotate(quat, np.array([1.0, 0.0, 0.0]))[[1, 0]])
    q_yaw = G.mul(G.from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw), flip)
    base = pos - G.rotate(q_yaw, np.array([0.0, 0.0, 0.0]))
    return wrist_for(gl, "left", scale, obj, base, q_yaw)


def _plan_lid(rng, scale, cat, version):
    lid, pot = cat["lid"], cat["pot"]
    ppos = np.array([rng.uniform(-0.02, 0.02), 0.13, 0.0])
    lpos = np.array([rng.uniform(-0.02, 0.02), -0.12, 0.0])
    q0 = (1.0, 0.0, 0.0, 0.0)
    gl = find_grasp("pot", "left", scale, version)
    gr = find_grasp("lid", "right", scale, version)
    if gl is None or gr is None:
        raise LookupError("no physically valid grasp for lid_on_pot")
    wl = wrist_for(gl, "left", scale, pot, ppos, q0)
    wr = wrist_for(gr, "right", scale, lid, lpos, q0)
    above = ppos + np.array([0.0, 0.0, pot.height + 0.05])
    wr_above = (wr[0] - lpos + above, wr[1])
    wr_on = (wr[0] - lpos + ppos + [0, 0, pot.height + 0.004], wr[1])
    dl = grasp_rotation(gl.kind, gl.yaw, "left")[:, 0]
    dr = grasp_rotation(gr.kind, gr.yaw, "right")[:, 0]
    fd = {"right": _fdes(lid, gr, rng), "left": _fdes(pot, gl, rng) * 0.6}
    segs = [Segment("approach", 0.7, wrist={"left": (wl[0] - 0.06 * dl + [0, 0, 0.02], wl[1]),
                                           "right": (wr[0] - 0.06 * dr + [0, 0, 0.02], wr[1])},
                    fingers={"left": "open", "right": "open"}),
            Segment("approach", 0.5, wrist={"left": wl, "right": wr}, fingers={"left": "open", "right": "open"}),
            Segment("grasp", GRASP_S, fingers={"left": "close", "right": "close"}),
            Segment("manipulate", 0.8, wrist={"right": (wr[0] + [0, 0, 0.1], wr[1])}),
            Segment("manipulate", 1.2, wrist={"right": wr_above}),
            Segment("manipulate", 0.9, wrist={"right": wr_on}),
            Segment("release", 0.6, fingers={"left": "open", "right": "open"}),
            Segment("release", 0.6, wrist={"right": (wr_on[0] + [0, 0, 0.06], wr_on[1]),
                                           "left": (wl[0] - 0.06 * dl + [0, 0, 0.03], wl[1])},
                    fingers={"left": "open", "right": "open"})]
    init = {"right": (wr[0] - 0.1 * dr + [0, 0, 0.12], wr[1]), "left": (wl[0] - 0.1 * dl + [0, 0, 0.1], wl[1])}
    return TaskPlan("lid_on_pot", ("right", "left"), [(lid, tuple(lpos), q0), (pot, tuple(ppos), q0)], init,
                    Program(segs, fd, {"right": gr.digits, "left": gl.digits}), {"right": "lid", "left": "pot"},
                    0.1, DESCRIPTIONS["lid_on_pot"], lifted=("lid",))

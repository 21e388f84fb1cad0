"""Scripted demonstrations: wrist waypoints with minimum-jerk timing and force-limited fingers.

A :class:`Program` is a list of :class:`Segment` s. Each segment moves each hand's wrist target to a
pose (or holds it), optionally adds an oscillation, and gives each hand a finger mode:

* ``open``  - closures relax toward 0;
* ``close`` - digits in use close until their glove force rises, then an integral loop holds the
  task's grip force ``f_des`` (N per digit); unused digits rest half-curled;
* ``hold``  - keep regulating ``f_des`` (the grip during task motion);
* ``point`` - the index extended, the other digits curled away (approaching a press);
* ``press`` - the ``point`` posture while the *wrist* presses down until the index force reaches
  ``f_des``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ...sim import geometry as G
from .sim import DemoSim

CLOSE_RATE = 1.4  # closure per second before contact
RELEASE_RATE = 2.0
FORCE_GAIN = 0.06  # closure per N·s of force error
CONTACT_N = 0.15


def min_jerk(tau):
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


@dataclass
class Segment:
    phase: str
    duration: float
    wrist: dict = field(default_factory=dict)  # side -> (pos, quat) end pose, or callable(sim); missing = hold
    fingers: dict = field(default_factory=dict)  # side -> mode
    wobble: dict = field(default_factory=dict)  # side -> callable(t) -> position offset


@dataclass
class Program:
    segments: list[Segment]
    f_des: dict  # side -> [5] N
    digits: dict  # side -> [5] bool, digits used in the grasp
    rest_closure: float = 0.35


def run(sim: DemoSim, prog: Program, check: Callable[[float, Segment], str | None] | None = None):
    """Execute a program, recording every 120 Hz frame. Returns (phases, reason or None)."""
    t, dt = 0.0, 1.0 / 120.0
    target = {s: (sim.data.mocap_pos[sim.ids[s]["mocap"]].copy(), sim.data.mocap_quat[sim.ids[s]["mocap"]].copy())
              for s in sim.sides}
    closure = {s: np.zeros(5) for s in sim.sides}
    press_z = {}
    phases: list[list] = []
    for seg in prog.segments:
        if phases and phases[-1][0] == seg.phase:
            phases[-1][2] = t + seg.duration
        else:
            phases.append([seg.phase, t, t + seg.duration])
        start = {s: target[s] for s in sim.sides}
        ends = {s: (w(sim) if callable(w) else w) for s, w in seg.wrist.items()}  # callables see the sim now
        n = max(1, int(round(seg.duration * 120)))
        for k in range(n):
            tau = min_jerk((k + 1) / n)
            for s in sim.sides:
                p0, q0 = start[s]
                if s in ends:
                    p1, q1 = ends[s]
                    pos, quat = p0 + tau * (np.asarray(p1) - p0), G.slerp(q0, np.asarray(q1), tau)
                else:
                    pos, quat = p0.copy(), q0
                mode = seg.fingers.get(s, "hold")
                if mode == "press":
                    f = sim.finger_force(s)[1]
                    press_z[s] = press_z.get(s, 0.0) - 0.004 * np.clip(prog.f_des[s][1] - f, -3, 3) * dt * 8
                    pos = pos + np.array([0.0, 0.0, press_z[s]])
                else:
                    press_z.pop(s, None)
                if s in seg.wobble:
                    pos = pos + seg.wobble[s]((k + 1) * dt)
                sim.set_wrist(s, pos, quat)
                if k == n - 1:
                    target[s] = (np.asarray(ends[s][0], float), np.asarray(ends[s][1], float)) if s in ends else (p0, q0)
                closure[s] = _fingers(sim, s, mode, closure[s], prog, dt)
            sim.step_frame()
            t += dt
            sim.record(t)
            if check is not None:
                reason = check(t, seg)
                if reason:
                    return [tuple(p) for p in phases], reason
    return [tuple(p) for p in phases], None


def _fingers(sim: DemoSim, side: str, mode: str, c: np.ndarray, prog: Program, dt: float) -> np.ndarray:
    c = c.copy()
    used = np.asarray(prog.digits[side], bool)
    if mode == "open":
        c = np.maximum(c - RELEASE_RATE * dt, 0.0)
    elif mode in ("press", "point"):
        c = np.array([0.55, 0.0, 0.8, 0.8, 0.8])
    elif mode in ("close", "hold"):
        f = sim.finger_force(side)
        fd = np.asarray(prog.f_des[side], float)
        free = f < CONTACT_N
        grow = np.where(free, CLOSE_RATE * dt if mode == "close" else 0.3 * dt, FORCE_GAIN * (fd - f) * dt)
        c = np.where(used, c + grow, np.minimum(c + CLOSE_RATE * dt, prog.rest_closure))
    sim.set_closure(side, c)
    return c

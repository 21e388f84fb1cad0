"""Wall time by phase of one process: data generation, retargeting, the grasp search, training, evaluation.

``with phase("retargeting"):`` adds the block's wall time to that phase; phases nest exclusively (a phase
entered inside another pauses the outer one), so the phases of a run add up to its wall time less the
start-up. :func:`summary` is the line a run prints at its end, with the install time ``make run`` passes
in ``TACTISKILL_INSTALL_S``."""

from __future__ import annotations

import os
import time
from contextlib import contextmanager

_TOTALS: dict[str, float] = {}
_STACK: list[list] = []  # [name, start of the current stretch]
_JOB: list = []  # [start of this job], None for the process's first job
_IMPORTED = time.perf_counter()
ORDER = ("data generation", "retargeting", "grasp search", "training", "evaluation")


@contextmanager
def phase(name: str):
    now = time.perf_counter()
    if _STACK:
        outer = _STACK[-1]
        _TOTALS[outer[0]] = _TOTALS.get(outer[0], 0.0) + now - outer[1]
    _STACK.append([name, now])
    try:
        yield
    finally:
        now = time.perf_counter()
        _, start = _STACK.pop()
        _TOTALS[name] = _TOTALS.get(name, 0.0) + now - start
        if _STACK:
            _STACK[-1][1] = now


def phases() -> dict[str, float]:
    """Seconds per phase so far, in the order the phases were first entered."""
    return dict(_TOTALS)


def reset() -> None:
    _TOTALS.clear()
    _STACK.clear()
    _JOB.clear()


def begin_job() -> None:
    """A job starts (a sweep runs several in one process): its phases start from zero, and its wall time
    from now, except the process's first job, which also counts the process's start-up."""
    later = bool(_JOB)
    reset()
    _JOB.append(time.perf_counter() if later else None)


def process_seconds() -> float:
    """Wall seconds since this process started (Linux ``/proc``; elsewhere since this module's import)."""
    try:
        with open("/proc/self/stat") as f:
            ticks = int(f.read().rsplit(")", 1)[1].split()[19])
        with open("/proc/uptime") as f:
            return float(f.read().split()[0]) - ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return time.perf_counter() - _IMPORTED


def _fmt(s: float) -> str:
    s = round(s)
    return f"{s // 60} min {s % 60:02d} s" if s >= 60 else f"{s} s"


def summary() -> tuple[str, dict[str, float]]:
    """``wall time <total>: install ..., data generation ..., ...`` and the figures behind it (seconds;
    ``install`` only when ``make`` passed it; ``start-up and the rest``: the process's time outside every phase)."""
    out: dict[str, float] = {}
    first = not _JOB or _JOB[0] is None  # the install preceded the process's first job only
    install = os.environ.get("TACTISKILL_INSTALL_S") if first else None
    if install is not None:
        try:
            out["install"] = float(install)
        except ValueError:
            pass
    wall = process_seconds() if first else time.perf_counter() - _JOB[0]
    done = phases()
    out.update({k: done.pop(k) for k in ORDER if k in done})  # the pipeline's order, then any other
    out.update(done)
    out["start-up and the rest"] = max(wall - sum(phases().values()), 0.0)
    total = wall + out.get("install", 0.0)
    out["total"] = total
    parts = ", ".join(f"{k} {_fmt(v)}" for k, v in out.items() if k != "total")
    return f"wall time {_fmt(total)}: {parts}", out

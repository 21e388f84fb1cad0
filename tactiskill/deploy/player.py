"""The safe player: streams a command trajectory to the hand at a fixed rate.

Everything is validated before the first byte goes out (:func:`check_play`, :func:`load_commands`):
the rate is finite and within (0, 200] Hz, ``max_step`` an integer in [1, :data:`MAX_STEP_CEILING`],
the hand id within the protocol's range, and every command finite and, after rounding, within [0, 1000]
or exactly -1 (the protocol's "keep the current angle", sent as -1). A bad value is refused with the
argument or the file field it came from, never clamped or wrapped.

Dry run unless a hand is given: frames are printed and logged, nothing is sent. With a hand, the stream
starts from the hand's measured angles and moves toward each command by at most ``max_step`` per frame
(:func:`limit_stream`); after each write the actual angles and forces are read back into the log (CSV,
one row per step, flushed as it goes). Ctrl-C or a device error stops the stream cleanly (the log keeps
what was played; a device error is re-raised with the step).
"""

from __future__ import annotations

import csv
import logging
import math
import time
from pathlib import Path

import numpy as np

from . import inspire_protocol as P
from .commands import CMD_MAX, CMD_MIN
from .transport import DeviceError

log = logging.getLogger(__name__)
KEEP = -1  # the protocol's "do not move this actuator"
MAX_RATE_HZ = 200.0
MAX_STEP_CEILING = 250  # command units per frame: a full 0..1000 sweep takes at least 4 frames


def check_commands(cmd, where: str) -> np.ndarray:
    """Commands [T, 6] as int64 after rounding; refuses (ValueError naming ``where``, the frame and the
    actuator) anything that is not finite or not within [0, 1000] or exactly -1."""
    cmd = np.asarray(cmd, dtype=np.float64)
    if cmd.ndim != 2 or cmd.shape[1] != P.NUM_DOF or len(cmd) == 0:
        raise ValueError(f"{where}: commands must be a non-empty [T, {P.NUM_DOF}] array, got shape {cmd.shape}")
    bad = ~np.isfinite(cmd)
    if bad.any():
        t, k = np.argwhere(bad)[0]
        raise ValueError(f"{where}: commands[{t}, {k}] = {cmd[t, k]} is not a finite number")
    keep = cmd == KEEP
    rounded = np.rint(cmd)
    bad = ~keep & ((rounded < CMD_MIN) | (rounded > CMD_MAX))
    if bad.any():
        t, k = np.argwhere(bad)[0]
        raise ValueError(f"{where}: commands[{t}, {k}] = {cmd[t, k]:g} is outside [{CMD_MIN}, {CMD_MAX}] "
                         f"(or exactly {KEEP}, keep); {int(bad.sum())} such values")
    return np.where(keep, KEEP, rounded).astype(np.int64)


def check_play(rate_hz, max_step, hand_id) -> tuple[float, int, int]:
    """The player's scalar arguments, validated: (rate Hz, max_step, hand id)."""
    try:
        rate = float(rate_hz)
    except (TypeError, ValueError):
        raise ValueError(f"play: rate={rate_hz!r} is not a number") from None
    if not (math.isfinite(rate) and 0.0 < rate <= MAX_RATE_HZ):
        raise ValueError(f"play: rate={rate_hz} Hz must be a finite number in (0, {MAX_RATE_HZ:g}]")
    if isinstance(max_step, bool) or not isinstance(max_step, int | np.integer) or not 1 <= max_step <= MAX_STEP_CEILING:
        raise ValueError(f"play: max_step={max_step} must be an integer in [1, {MAX_STEP_CEILING}] (command units per frame)")
    lo, hi = P.HAND_ID_RANGE
    if isinstance(hand_id, bool) or not isinstance(hand_id, int | np.integer) or not lo <= hand_id <= hi:
        raise ValueError(f"play: hand_id={hand_id} must be an integer in [{lo}, {hi}] (the protocol's range)")
    return rate, int(max_step), int(hand_id)


def load_commands(path) -> tuple[np.ndarray, float]:
    """Hand commands [T, 6] (hand 0, validated by :func:`check_commands`) and their rate from an export file
    (see ``deploy.export``)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"play: {path} does not exist")
    try:
        with np.load(path, allow_pickle=False) as z:
            cmd, rate = np.asarray(z["commands"]), np.asarray(z["command_rate_hz"])
    except KeyError as e:
        raise ValueError(f"play: {path}: no field {e} (a tactiskill command file has commands, command_rate_hz)") from e
    except Exception as e:  # not an npz at all (text, a truncated archive, a pickle)
        raise ValueError(f"play: {path} is not a tactiskill command file (.npz): {type(e).__name__}: {e}") from e
    if cmd.ndim == 3:
        cmd = cmd[0]
    if rate.shape != () or not np.issubdtype(rate.dtype, np.number):
        raise ValueError(f"play: {path}: command_rate_hz must be one number, got {rate!r}")
    rate = float(rate)
    if not (math.isfinite(rate) and 0.0 < rate <= MAX_RATE_HZ):
        raise ValueError(f"play: {path}: command_rate_hz={rate} must be a finite number in (0, {MAX_RATE_HZ:g}]")
    return check_commands(cmd, f"play: {path}"), rate


def limit_stream(cmd: np.ndarray, start: np.ndarray, max_step: int) -> np.ndarray:
    """The frames to send for validated commands ``cmd`` [T, 6] (int, [0, 1000] or -1) from the hand's
    measured angles ``start`` [6] ([0, 1000]): each frame moves every actuator toward its command by at most
    ``max_step``; a -1 ("keep") is sent as -1 and that actuator stays where it was."""
    prev = np.asarray(start, dtype=np.int64).copy()
    out = np.empty_like(cmd, dtype=np.int64)
    for t, c in enumerate(np.asarray(cmd, dtype=np.int64)):
        keep = c == KEEP
        prev = np.where(keep, prev, prev + np.clip(c - prev, -max_step, max_step))
        out[t] = np.where(keep, KEEP, prev)
    return out


def dry_run_start(cmd: np.ndarray) -> np.ndarray:
    """Where a dry run assumes the hand starts: each actuator's first commanded value (0 if never commanded)."""
    start = np.zeros(cmd.shape[1], dtype=np.int64)
    for k in range(cmd.shape[1]):
        given = cmd[:, k][cmd[:, k] != KEEP]
        start[k] = given[0] if len(given) else 0
    return start


def play(cmd, rate_hz: float, hand=None, max_step: int = 50, log_path: Path | None = None, echo=print,
         hand_id: int | None = None) -> dict:
    """Stream ``cmd`` [T, 6]; ``hand`` None is a dry run. Returns a summary dict."""
    hand_id = getattr(hand, "hand_id", 1) if hand_id is None else hand_id
    rate_hz, max_step, hand_id = check_play(rate_hz, max_step, hand_id)
    cmd = check_commands(cmd, "play")
    if hand is None:
        start = dry_run_start(cmd)
    else:
        start = np.asarray(hand.angles(), dtype=np.int64)
        if start.shape != (P.NUM_DOF,) or (start < CMD_MIN).any() or (start > CMD_MAX).any():
            raise DeviceError(f"play: the hand reported angles {start.tolist()} outside [{CMD_MIN}, {CMD_MAX}]; not moving it")
    stream = limit_stream(cmd, start, max_step)
    limited = int((stream != cmd).sum())
    period = 1.0 / rate_hz
    f = open(log_path, "w", newline="") if log_path else None
    writer = csv.writer(f) if f else None
    if writer:
        writer.writerow(["step", "t", *[f"cmd{k}" for k in range(6)], *[f"angle{k}" for k in range(6)],
                         *[f"force{k}" for k in range(6)]])
    status, played, t0 = "completed", 0, time.perf_counter()
    try:
        for t, c in enumerate(stream):
            target = t0 + t * period
            while (dt := target - time.perf_counter()) > 0:
                time.sleep(min(dt, 0.01))
            if hand is None:
                echo(f"[dry-run] step {t:5d} {P.write_registers_frame(P.ANGLE_SET, c.tolist(), hand_id).hex(' ')}")
                angles, forces = [""] * 6, [""] * 6
            else:
                try:
                    hand.set_angles(c.tolist())
                    angles, forces = hand.angles(), hand.forces()
                except DeviceError as e:
                    status = f"device error at step {t}: {e}"
                    raise DeviceError(status) from e
            if writer:
                writer.writerow([t, f"{time.perf_counter() - t0:.4f}", *c.tolist(), *angles, *forces])
                f.flush()
            played += 1
    except KeyboardInterrupt:
        status = f"interrupted at step {played}"
        log.warning("play: %s; stopped cleanly", status)
    finally:
        if f:
            f.close()
    return {"status": status, "steps": played, "total": len(stream), "limited": limited,
            "seconds": time.perf_counter() - t0}

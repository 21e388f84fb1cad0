"""The safe player: streams a command trajectory to the hand at a fixed rate.

Dry run unless ``execute``: frames are printed and logged, nothing is sent. Every command is clamped to
[0, 1000] and its change per step limited to ``max_step``; after each write the actual angles and
forces are read back into the log (CSV, one row per step, flushed as it goes). Ctrl-C or a device error
stops the stream cleanly (the log keeps what was played; a device error is re-raised with the step).
"""

from __future__ import annotations

import csv
import logging
import time
from pathlib import Path

import numpy as np

from . import inspire_protocol as P
from .commands import CMD_MAX, CMD_MIN
from .transport import DeviceError

log = logging.getLogger(__name__)


def load_commands(path) -> tuple[np.ndarray, float]:
    """Hand commands [T, 6] (hand 0) and their rate from an export file (see ``deploy.export``)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"play: {path} does not exist")
    try:
        with np.load(path, allow_pickle=False) as z:
            cmd, rate = np.asarray(z["commands"]), float(z["command_rate_hz"])
    except (KeyError, ValueError, OSError) as e:
        raise ValueError(f"play: {path} is not a tactiskill command file (commands, command_rate_hz): {e}") from e
    if cmd.ndim == 3:
        cmd = cmd[0]
    if cmd.ndim != 2 or cmd.shape[1] != 6:
        raise ValueError(f"play: {path}: commands must be [T, 6] (or [H, T, 6]), got {cmd.shape}")
    if not np.all(np.isfinite(cmd)):
        raise ValueError(f"play: {path}: commands contain NaN or inf")
    return cmd, rate


def safe_stream(cmd: np.ndarray, max_step: int, start: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Clamp to [0, 1000] and limit the per-step change; returns (stream, number of clamped values)."""
    cmd = np.asarray(cmd, dtype=np.int64)
    clamped = int(((cmd < CMD_MIN) | (cmd > CMD_MAX)).sum())
    cmd = np.clip(cmd, CMD_MIN, CMD_MAX)
    out = np.empty_like(cmd)
    prev = cmd[0] if start is None else np.asarray(start, dtype=np.int64)
    for t in range(len(cmd)):
        prev = prev + np.clip(cmd[t] - prev, -max_step, max_step)
        out[t] = prev
    return out, clamped


def play(cmd: np.ndarray, rate_hz: float, hand=None, max_step: int = 50, log_path: Path | None = None,
         echo=print) -> dict:
    """Stream ``cmd`` [T, 6]; ``hand`` None is a dry run. Returns a summary dict."""
    if rate_hz <= 0 or rate_hz > 200:
        raise ValueError(f"play: rate {rate_hz} Hz out of range (0, 200]")
    start = np.asarray(hand.angles()) if hand is not None else None
    stream, clamped = safe_stream(cmd, int(max_step), start)
    if clamped:
        log.warning("play: %d command values outside [0, 1000] were clamped", clamped)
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
            frame = P.write_registers_frame(P.ANGLE_SET, c.tolist(), getattr(hand, "hand_id", 1))
            if hand is None:
                echo(f"[dry-run] step {t:5d} {frame.hex(' ')}")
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
    return {"status": status, "steps": played, "total": len(stream), "clamped": clamped,
            "seconds": time.perf_counter() - t0}

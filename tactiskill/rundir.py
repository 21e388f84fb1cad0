"""One run, one directory: a lock while a process writes into it, no new run into a directory that
already holds one, stale temporary files removed, and on resume the logged curves cut back to the
checkpoint so that no step is logged twice."""

from __future__ import annotations

import atexit
import csv
import os
import socket
from pathlib import Path

from .checkpoint import CHECKPOINT, EXPORT
from .io import atomic_path

LOCK = ".lock"


class RunDirError(RuntimeError):
    """A run directory that this process may not write into (names the directory and what to do)."""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def held(run_dir: Path) -> list[Path]:
    """What in ``run_dir`` makes it a run's: its checkpoint, its policy, its evaluation, its logged curves."""
    run_dir = Path(run_dir)
    found = [p for p in (CHECKPOINT, EXPORT, Path("eval/metrics.json")) if (run_dir / p).is_file()]
    return found + ([Path("logs")] if any((run_dir / "logs").glob("**/*.csv")) else [])


def claim(run_dir: Path, resume: bool) -> Path:
    """Lock ``run_dir`` for this process (released at exit). Refuses a directory another live process on
    this host holds, and a new run (not ``resume``) into a directory that already holds a checkpoint, a
    policy or logged curves; a lock left by a dead process is taken over."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    lock, me = run_dir / LOCK, f"{socket.gethostname()} {os.getpid()}"
    while True:
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                host, pid = lock.read_text().split()
            except (OSError, ValueError):
                host, pid = "", "0"
            if host == socket.gethostname() and int(pid) != os.getpid() and _alive(int(pid)):
                raise RunDirError(f"{run_dir}: process {pid} is writing into this run directory; wait for it, "
                                  f"or give this run another hydra.run.dir") from None
            if host and host != socket.gethostname():
                raise RunDirError(f"{run_dir}: locked by {host} (process {pid}); if that run is gone, delete "
                                  f"{lock}") from None
            lock.unlink(missing_ok=True)  # left by a process that died
            continue
        with os.fdopen(fd, "w") as f:
            f.write(me)
        break
    atexit.register(lambda: lock.unlink(missing_ok=True) if lock.is_file() and lock.read_text() == me else None)
    if not resume:
        found = held(run_dir)
        if found:
            lock.unlink(missing_ok=True)
            raise RunDirError(f"{run_dir} already holds a run ({', '.join(map(str, found))}); continue it with "
                              f"resume={run_dir}, or give the new run another hydra.run.dir")
    for tmp in run_dir.rglob(".*.tmp"):  # an interrupted atomic write (io.atomic_path), never a finished file
        tmp.unlink(missing_ok=True)
    return lock


def cut_curves(csv_dir: Path, step: int) -> int:
    """Drop the rows logged after ``step`` (the resumed checkpoint's) from every ``step,value`` CSV under
    ``csv_dir``, atomically; returns how many rows went."""
    dropped = 0
    for path in sorted(Path(csv_dir).rglob("*.csv")):
        with path.open(newline="") as f:
            rows = list(csv.reader(f))
        keep = [r for r in rows if not (r and _number(r[0]) is not None and _number(r[0]) > step)]
        if len(keep) != len(rows):
            dropped += len(rows) - len(keep)
            with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
                csv.writer(f).writerows(keep)
    return dropped


def _number(s: str) -> float | None:
    try:
        return float(s)
    except ValueError:
        return None

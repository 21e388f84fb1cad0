"""Atomic writes: the target is replaced whole or not at all, and gets the mode an ordinary open would."""

import os
import stat

import pytest

from tactiskill.io import atomic_path, atomic_write_text


@pytest.mark.parametrize("umask,mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_written_files_honour_the_umask(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        atomic_write_text(tmp_path / "a.txt", "x")
        with open(tmp_path / "plain.txt", "w") as f:
            f.write("x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == mode
    assert stat.S_IMODE((tmp_path / "plain.txt").stat().st_mode) == mode


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "ckpt.txt"
    atomic_write_text(target, "old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("killed mid-write")
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["ckpt.txt"]


def test_a_run_directory_held_by_a_live_process_is_refused(tmp_path):
    import socket
    import subprocess

    from tactiskill.rundir import LOCK, RunDirError, claim

    other = subprocess.Popen(["sleep", "30"])
    try:
        (tmp_path / LOCK).write_text(f"{socket.gethostname()} {other.pid}")
        with pytest.raises(RunDirError, match=f"process {other.pid} is writing"):
            claim(tmp_path, resume=True)
    finally:
        other.kill()
        other.wait()
    assert claim(tmp_path, resume=True).read_text().endswith(f" {os.getpid()}")  # a dead holder's lock is taken over

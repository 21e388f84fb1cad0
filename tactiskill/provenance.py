"""Where a run came from: the git commit of the code (and whether the working tree had uncommitted
changes to tracked files), the command-line overrides it was launched with, the host, Python and the
versions of the packages that shape a result. Written to ``<run>/provenance.json`` when a run starts, to
the ``provenance`` node of ``<run>/config.yaml`` and into ``<run>/eval/metrics.json``; the report groups
runs by the overrides."""

from __future__ import annotations

import json
import platform
import socket
import subprocess
from importlib import metadata
from pathlib import Path

from .io import atomic_write_text

PACKAGE_DIR = Path(__file__).resolve().parent
FILE = "provenance.json"
PACKAGES = ("tactiskill", "torch", "torchrl", "tensordict", "mujoco", "numpy", "hydra-core", "optuna", "coacd", "trimesh")


def git_state(path: Path = PACKAGE_DIR) -> dict:
    """``{"commit": sha or None, "dirty": bool or None}`` of the repository holding ``path`` (None where
    git or a repository is missing, e.g. an installed wheel)."""
    def git(*args):
        return subprocess.run(["git", "-C", str(path), *args], capture_output=True, text=True, timeout=10)

    try:
        head = git("rev-parse", "HEAD")
        if head.returncode != 0:
            return {"commit": None, "dirty": None}
        status = git("status", "--porcelain", "--untracked-files=no")
        return {"commit": head.stdout.strip(), "dirty": bool(status.stdout.strip()) if status.returncode == 0 else None}
    except (OSError, subprocess.TimeoutExpired):
        return {"commit": None, "dirty": None}


def environment() -> dict:
    """Host, Python and the installed versions of :data:`PACKAGES` (None: not installed)."""
    def version(name):
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return None

    return {"host": socket.gethostname(), "python": platform.python_version(),
            "packages": {p: version(p) for p in PACKAGES}}


def provenance(overrides) -> dict:
    """Everything this module records about a run started now with ``overrides``."""
    return {**git_state(), "overrides": [str(o) for o in overrides], **environment()}


def write_provenance(run_dir: Path, overrides) -> dict:
    info = provenance(overrides)
    atomic_write_text(Path(run_dir) / FILE, json.dumps(info, indent=2))
    return info


def read_overrides(run_dir: Path) -> list[str] | None:
    """The overrides a run was launched with: its ``provenance.json``, else Hydra's
    ``.hydra/overrides.yaml``; None when neither exists."""
    run_dir = Path(run_dir)
    if (run_dir / FILE).is_file():
        return list(json.loads((run_dir / FILE).read_text())["overrides"])
    hydra = run_dir / ".hydra" / "overrides.yaml"
    if hydra.is_file():
        from omegaconf import OmegaConf

        return [str(o) for o in OmegaConf.load(hydra)]
    return None

"""Where a run came from: the git commit of the code (and whether the working tree had uncommitted
changes to tracked files), the command-line overrides it was launched with, the host, Python, the
versions of the packages that shape a result and the processor paths they run on (:func:`cpu`). Written
to ``<run>/provenance.json`` when a run starts, to the ``provenance`` node of ``<run>/config.yaml`` and into
``<run>/eval/metrics.json``; the report groups runs by the overrides."""

from __future__ import annotations

import json
import os
import platform
import socket
import subprocess
from importlib import metadata
from pathlib import Path

from . import simd
from .io import atomic_write_text

PACKAGE_DIR = Path(__file__).resolve().parent
FILE = "provenance.json"
INPUTS = "inputs.json"  # the references' fingerprint (tactiskill.retarget.cache.fingerprint), written by training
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
            "packages": {p: version(p) for p in PACKAGES}, "cpu": cpu()}


SIMD = ("SSE42", "AVX", "FMA3", "AVX2", "AVX512F", "AVX512_SKX", "AVX512_ICL", "AVX512_SPR")


def cpu() -> dict:
    """The processor and the instruction paths numpy and torch dispatch to at run time (the same code and
    inputs on another path round differently, and a contact-rich rollout makes that difference grow):
    ``features``, the processor's; ``numpy`` and ``torch``, :func:`tactiskill.simd.paths`; ``pin``, the two
    variables :mod:`tactiskill.simd` reads (None: unset)."""
    out = {"machine": platform.machine(), "processor": _model_name(),
           "pin": {v: os.environ.get(v) for v in (simd.TORCH_VAR, simd.NUMPY_VAR)}}
    try:
        from numpy._core._multiarray_umath import __cpu_features__

        out["features"] = [f for f in SIMD if __cpu_features__.get(f)]
    except ImportError:
        out["features"] = None
    return {**out, **simd.paths()}


def _model_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def read_inputs(run_dir: Path | None) -> dict | None:
    """A run's :data:`INPUTS` record, None where it has none (a run before it existed, or no run dir)."""
    path = Path(run_dir) / INPUTS if run_dir is not None else None
    return json.loads(path.read_text()) if path is not None and path.is_file() else None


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

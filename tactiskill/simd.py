"""One floating-point arithmetic on every x86-64 processor with AVX2.

torch and numpy choose their CPU kernels when they start, by the processor's instruction set: on a
processor with AVX-512 they take AVX-512 kernels, elsewhere AVX2 ones. The two round differently in the
last bit, and the retargeting's optimisation turns that bit into references that differ by millimetres
(measured: a reference's wrist 3.7 mm, its joints 0.05 rad), so the same command on two machines trained
and scored against different references. :func:`pin` (called by ``import tactiskill``, before either
library loads) asks both for their AVX2 kernels on every processor that has AVX2; a value the user set
is kept (``ATEN_CPU_CAPABILITY=avx512 NPY_DISABLE_CPU_FEATURES= python -m tactiskill`` runs the native
kernels). What a run actually dispatched to is recorded in its ``provenance.json`` (``cpu``)."""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

# torch's ATen kernels: AVX2 even where the processor has AVX-512
TORCH_VAR, TORCH_VALUE = "ATEN_CPU_CAPABILITY", "avx2"
# numpy (>= 2.4) dispatch targets above AVX2 (x86-64-v4 and the AVX-512 extensions); names numpy does not
# know are ignored by it
NUMPY_VAR, NUMPY_VALUE = "NPY_DISABLE_CPU_FEATURES", "X86_V4 AVX512_ICL AVX512_SPR"


def has_avx2(cpuinfo: Path = Path("/proc/cpuinfo")) -> bool:
    """True on an x86-64 processor whose flags in ``/proc/cpuinfo`` include AVX2 and FMA (what torch's AVX2
    kernels need); False elsewhere, e.g. on macOS and Windows, which are not pinned."""
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return False
    try:
        text = cpuinfo.read_text()
    except OSError:
        return False
    flags = next((line.split(":", 1)[1].split() for line in text.splitlines() if line.startswith("flags")), [])
    return "avx2" in flags and "fma" in flags


def pin(environ=os.environ, loaded=None) -> dict[str, str]:
    """Set the two variables (where unset) on a processor with AVX2; return what was set. A library already
    imported keeps its kernels (numpy reads its variable when it loads; torch at its first operation), so a
    library in ``loaded`` (default: ``sys.modules``) is left alone."""
    loaded = sys.modules if loaded is None else loaded
    if not has_avx2():
        return {}
    out = {}
    for var, value, module in ((TORCH_VAR, TORCH_VALUE, "torch"), (NUMPY_VAR, NUMPY_VALUE, "numpy")):
        if var not in environ and module not in loaded:
            environ[var] = out[var] = value
    return out


def paths() -> dict:
    """The kernel paths this process computes on: ``numpy``, its enabled dispatch targets (``__cpu_dispatch__``
    less those disabled), and ``torch``, ATen's capability (None: the library is missing)."""
    out = {}
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

        out["numpy"] = [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
    except ImportError:
        out["numpy"] = None
    try:
        import torch

        out["torch"] = torch.backends.cpu.get_cpu_capability()
    except (ImportError, AttributeError):
        out["torch"] = None
    return out


def kernels() -> str:
    """:func:`paths` as one string (``torch:AVX2;numpy:X86_V3``): part of every retargeting cache key, so that
    references made on one path are never read as another's."""
    p = paths()
    return f"torch:{p['torch']};numpy:{','.join(p['numpy'] or []) or 'baseline'}"

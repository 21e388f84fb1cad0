"""TactiSkill: tactile-guided human-to-robot dexterous manipulation on TorchRL and MuJoCo."""

import os as _os
import sys as _sys

__version__ = "0.1.0"

# headless Linux (no display): offscreen rendering through EGL unless the user chose a backend
if _sys.platform.startswith("linux") and not _os.environ.get("DISPLAY"):
    _os.environ.setdefault("MUJOCO_GL", "egl")

# the same CPU kernels on every x86-64 machine with AVX2, set before numpy and torch load (see simd.py)
from . import simd as _simd  # noqa: E402

_simd.pin()


def make_env(overrides=None, num_envs=None, **kwargs):
    """Compose ``conf/`` with Hydra ``overrides`` and return the transformed tracking env."""
    from .envs.factory import make_env as _make_env

    return _make_env(overrides, num_envs, **kwargs)


__all__ = ["make_env"]

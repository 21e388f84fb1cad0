"""Atomic checkpoints and the exported policy.

``checkpoints/latest.pt`` holds everything a resumed run needs (actor, critic, optimiser, lr schedule,
normaliser statistics inside the modules, RNG states, counters, the logger's run id); it is written to
a temporary file and renamed, so a kill at any moment leaves the previous checkpoint intact.
``policy.pt`` is the export for evaluation and deployment: the actor alone (no critic, no privileged
keys) with what is needed to rebuild it.
"""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import torch

from .io import atomic_path
from .migrate import migrate_config

CHECKPOINT = Path("checkpoints") / "latest.pt"
EXPORT = Path("policy.pt")
EXPORT_FORMAT = "tactiskill-policy/1"


def rng_state() -> dict:
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()}


def set_rng_state(state: dict) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])


def save(path: Path, obj: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        torch.save(obj, tmp)


def load(path: Path, what: str = "checkpoint") -> dict:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what}: {path} does not exist")
    try:
        return torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # truncated or foreign file
        raise ValueError(f"{what}: {path} is not a readable tactiskill file ({type(e).__name__}: {e})") from e


def load_export(path) -> dict:
    """The exported policy of a run directory or a ``policy.pt`` path, validated."""
    path = Path(path)
    if path.is_dir():
        path = path / EXPORT
    obj = load(path, "policy")
    fmt = obj.get("format") if isinstance(obj, dict) else None
    if fmt != EXPORT_FORMAT:
        raise ValueError(f"policy: {path} is not a {EXPORT_FORMAT} export (format={fmt!r})")
    obj["config"] = migrate_config(obj["config"])
    obj["residual"] = obj["config"]["algo"]["residual"]
    obj.setdefault("stage", obj["config"]["algo"]["stage"])  # exports from before the stage key
    return obj

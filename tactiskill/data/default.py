"""The embedded default dataset: synthetic TactiDex generated on first use into the cache."""

from __future__ import annotations

import logging
from pathlib import Path

from ..sim.objects import cache_dir
from ..timing import phase

log = logging.getLogger(__name__)
DEFAULT_SEED = 0
DEFAULT_NUM_SEQUENCES = 36


def default_root(num_sequences: int = DEFAULT_NUM_SEQUENCES, seed: int = DEFAULT_SEED,
                 holdout: int | None = None, balance: bool = False, version: int | None = None) -> Path:
    from .synthetic.objects import DATA_VERSION

    tail = ("" if holdout is None else f"-h{holdout}") + ("-balanced" if balance else "")
    v = DATA_VERSION if version is None else int(version)
    return cache_dir() / "datasets" / f"tactidex-synthetic-v{v}-seed{seed}-n{num_sequences}{tail}"


def ensure_default_dataset(num_sequences: int = DEFAULT_NUM_SEQUENCES, seed: int = DEFAULT_SEED,
                           workers: int | None = None, holdout: int | None = None, balance: bool = False,
                           version: int | None = None) -> Path:
    """Return the default dataset root, generating it (resumably) the first time (``holdout``, ``balance``
    and ``version`` (null: the current): see :func:`~tactiskill.data.synthetic.generate.generate_synthetic`)."""
    from .synthetic.objects import DATA_VERSION

    version = DATA_VERSION if version is None else int(version)
    root = default_root(num_sequences, seed, holdout, balance, version)
    if not (root / "manifest.json").exists() or not (root / "generate_state.json").exists() or _incomplete(root, num_sequences):
        from .synthetic.generate import generate_synthetic

        log.info("generating the default synthetic dataset (%d sequences) into %s", num_sequences, root)
        with phase("data generation"):
            stats = generate_synthetic(root, num_sequences, seed, workers=workers, holdout=holdout, balance=balance,
                                       version=version)
        log.info("generated: %s", stats)
    return root


def _incomplete(root: Path, n: int) -> bool:
    import json

    m = json.loads((root / "manifest.json").read_text())
    return len(m.get("sequences", [])) < n

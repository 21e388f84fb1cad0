"""The processed-demo cache: where a retargeted sequence is kept, and the key that says when it is stale.

A key is a SHA-256 over everything the retargeting reads: the sequence file, its gloves' calibration
files, its objects' meshes at their manifest scale, the retargeting config (:func:`_key_config`), the
code version and the CPU kernel paths it computes on (:func:`tactiskill.simd.kernels`: another path
gives other references). An entry is written atomically (``ProcessedDemo.save``)."""

from __future__ import annotations

import hashlib
import json
import tempfile
from pathlib import Path

from ..data.dataset import TactiDexDataset
from ..data.format import Sequence
from ..simd import kernels
from ..sim.objects import cache_dir
from .retarget import RetargetConfig

PROCESS_VERSION = 1


def cache_key(ds: TactiDexDataset, seq_id: str, cfg: RetargetConfig, seq: Sequence | None = None) -> str:
    """SHA-256 over the sequence file, its gloves' calibration files, its meshes, the config, version and kernels."""
    h = hashlib.sha256()
    h.update((ds.root / ds.entry(seq_id)["file"]).read_bytes())
    seq = seq if seq is not None else ds[seq_id]
    for hand in seq.hands.values():
        h.update((ds.root / ds.manifest["calibrations"][hand.calibration_id]).read_bytes())
    for name in seq.objects:
        h.update(ds.object_mesh(name).read_bytes())
    h.update(json.dumps(_key_config(cfg), sort_keys=True).encode())
    h.update(f"process-v{PROCESS_VERSION}".encode())
    h.update(kernels().encode())
    return h.hexdigest()[:24]


# options of the full collision model (added after the cache format's version): with the sparse model
# they change nothing and are not hashed, so sparse caches made before they existed stay valid
_FULL_MODEL_OPTIONS = ("collision_model", "smooth_fix", "segment_weight", "transfer_weight", "edge_weight", "edge_margin",
                       "segment_threshold", "segment_regions", "opposition_weight")
# options added later still, hashed only when on (non-zero), so caches made before them stay valid
_ZERO_IS_OFF = ("segment_weight", "transfer_weight", "table_weight", "edge_weight", "segment_threshold", "opposition_weight")
_NONE_IS_OFF = ("segment_regions",)  # hashed only when set
_ONLY_WITH = {"table_z": "table_weight", "edge_margin": "edge_weight"}  # hashed only where the option they qualify is on
# options applied to a demo after it is loaded (the commanded depth): never hashed
_POST_CACHE = ("depth_gain", "depth_max")


def _key_config(cfg: RetargetConfig) -> dict:
    """The config as hashed: float options as floats (``1`` and ``1.0`` are one setting)."""
    d = {k: float(v) if isinstance(getattr(RetargetConfig, k, None), float) else v for k, v in cfg.to_dict().items()}
    d = {k: v for k, v in d.items() if not (k in _ZERO_IS_OFF and v == 0) and k not in _POST_CACHE
         and not (k in _NONE_IS_OFF and v is None)
         and not (k in _ONLY_WITH and d[_ONLY_WITH[k]] == 0)}
    return d if cfg.collision_model != "sparse" else {k: v for k, v in d.items() if k not in _FULL_MODEL_OPTIONS}


def cache_path(key: str) -> Path:
    return cache_dir() / "processed" / f"{key}.npz"


def writable_cache(folder: Path) -> None:
    """Raise, before any work, if ``folder`` (the processed-demo cache) cannot take new entries (a write
    is tried: a permission bit says nothing to root or on a read-only mount)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise PermissionError(f"{folder}: the retargeting cache cannot be written ({exc.strerror}) and sequences "
                              "need retargeting; make it writable or point TACTISKILL_CACHE at a writable "
                              "directory") from None


def uncached(ds: TactiDexDataset, ids, cfg: RetargetConfig) -> list[str]:
    """The sequences of ``ids`` whose processed demo under ``cfg`` is not in the cache yet."""
    return [sid for sid in ids if not cache_path(cache_key(ds, sid, cfg)).is_file()]


def content_digest(path: Path) -> str:
    """SHA-256 over a cache entry's arrays (names, dtypes, shapes and bytes, in name order): what the
    retargeting produced, independent of when the file was written (the archive's own timestamps)."""
    import numpy as np

    h = hashlib.sha256()
    with np.load(path, allow_pickle=False) as z:
        for name in sorted(z.files):
            a = np.ascontiguousarray(z[name])
            h.update(f"{name}:{a.dtype.str}:{a.shape}".encode())
            h.update(a.tobytes())
    return h.hexdigest()


def fingerprint(ds: TactiDexDataset, ids, cfg: RetargetConfig) -> dict:
    """What a run's references rest on, for telling two runs' inputs apart: ``inputs``, a SHA-256 over the
    sorted sequences' cache keys (their files, calibrations, meshes and the retargeting config), and
    ``references``, one over their cached contents (:func:`content_digest`; the same inputs give different
    references where the retargeting's arithmetic differs, e.g. on another CPU)."""
    ids = sorted(set(ids))
    keys = [cache_key(ds, sid, cfg) for sid in ids]
    missing = [sid for sid, k in zip(ids, keys) if not cache_path(k).is_file()]
    if missing:
        raise FileNotFoundError(f"fingerprint: {len(missing)} sequences of {ds.root} not retargeted yet ({missing[:3]}...)")
    inputs = hashlib.sha256("".join(f"{sid}:{k};" for sid, k in zip(ids, keys)).encode()).hexdigest()
    refs = hashlib.sha256("".join(f"{sid}:{content_digest(cache_path(k))};" for sid, k in zip(ids, keys)).encode())
    return {"sequences": len(ids), "inputs": inputs, "references": refs.hexdigest()}

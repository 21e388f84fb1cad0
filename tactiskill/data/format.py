"""The TactiDex on-disk format, version 1.0 (documented in ``docs/data_format.md``).

One HDF5 file per sequence; a dataset root holds ``manifest.json``, ``sequences/``, ``objects/`` and
``calibration/``. Every reader validates what it reads and raises :class:`DataError` naming the file
and the field. Writers are atomic (temporary file + rename).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from . import layout as L
from .calibration import CalibrationRecords
from .glove import ADC_MAX
from ..io import atomic_path, atomic_write_text

FORMAT_VERSION = "1.0"
SUPPORTED_VERSIONS = ("1.0",)
SIDES = ("right", "left")
SIDE_CODE = {"RH": ("right",), "LH": ("left",), "BiH": ("right", "left")}
KIN_RATE_HZ = 120.0
TACTILE_RATE_HZ = 17.0
RATE_TOLERANCE = {"kinematics": 0.05, "tactile": 0.15}  # relative, on the median interval
QUAT_TOLERANCE = 1e-3
WORKSPACE_M = 5.0  # |coordinate| bound of every position (a motion-capture volume is ~1-2 m across)
NUM_KEYPOINTS = 21
KEYPOINT_NAMES = (
    "wrist", "thumb_cmc", "thumb_mcp", "thumb_ip", "thumb_tip",
    "index_mcp", "index_pip", "index_dip", "index_tip",
    "middle_mcp", "middle_pip", "middle_dip", "middle_tip",
    "ring_mcp", "ring_pip", "ring_dip", "ring_tip",
    "pinky_mcp", "pinky_pip", "pinky_dip", "pinky_tip",
)
TIP_KEYPOINTS = (4, 8, 12, 16, 20)


class DataError(ValueError):
    """Bad input data: the message names the file and the field."""


@dataclass
class HandStream:
    keypoints: np.ndarray  # [T, 21, 3] float32, m, world frame, MANO 21-keypoint order
    wrist_pos: np.ndarray  # [T, 3] float64, m
    wrist_quat: np.ndarray  # [T, 4] float64, wxyz
    tactile_time: np.ndarray  # [K] float64, s
    tactile_adc: np.ndarray  # [K, 162] uint16, raw ADC
    calibration_id: str


@dataclass
class ObjectTrack:
    pos: np.ndarray  # [T, 3] float64, m
    quat: np.ndarray  # [T, 4] float64, wxyz


@dataclass
class Annotations:
    task_id: str
    side: str  # RH, LH or BiH
    description: str
    phases: list[tuple[str, float, float]] = field(default_factory=list)  # (name, start s, end s)


@dataclass
class Sequence:
    sequence_id: str
    time: np.ndarray  # [T] float64 kinematic timestamps, s
    hands: dict[str, HandStream]
    objects: dict[str, ObjectTrack]
    annotations: Annotations
    subject: str
    hand_scale: float
    kin_rate_hz: float = KIN_RATE_HZ
    tactile_rate_hz: float = TACTILE_RATE_HZ
    format_version: str = FORMAT_VERSION
    debug: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def sides(self) -> tuple[str, ...]:
        return tuple(s for s in SIDES if s in self.hands)

    def phase(self, name: str) -> tuple[float, float] | None:
        for n, a, b in self.annotations.phases:
            if n == name:
                return a, b
        return None


# ---------------------------------------------------------------------------------------------
# writing

def write_sequence(path: Path, seq: Sequence) -> None:
    """Write one sequence atomically (a reader never sees a half-written file)."""
    with atomic_path(Path(path), ".h5") as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs.update({"format_version": seq.format_version, "sequence_id": seq.sequence_id,
                            "subject": seq.subject, "hand_scale": float(seq.hand_scale),
                            "kin_rate_hz": float(seq.kin_rate_hz), "tactile_rate_hz": float(seq.tactile_rate_hz)})
            f.create_dataset("time", data=seq.time)
            for side, h in seq.hands.items():
                g = f.create_group(f"hands/{side}")
                g.attrs["calibration_id"] = h.calibration_id
                for name in ("keypoints", "wrist_pos", "wrist_quat", "tactile_time", "tactile_adc"):
                    g.create_dataset(name, data=getattr(h, name), compression="gzip", compression_opts=4)
            for name, o in seq.objects.items():
                g = f.create_group(f"objects/{name}")
                g.create_dataset("pos", data=o.pos)
                g.create_dataset("quat", data=o.quat)
            a = f.create_group("annotations")
            a.attrs.update({"task_id": seq.annotations.task_id, "side": seq.annotations.side,
                            "description": seq.annotations.description})
            names = [p[0] for p in seq.annotations.phases]
            a.create_dataset("phase_name", data=np.array(names, dtype=h5py.string_dtype()))
            a.create_dataset("phase_start", data=np.array([p[1] for p in seq.annotations.phases], dtype=np.float64))
            a.create_dataset("phase_end", data=np.array([p[2] for p in seq.annotations.phases], dtype=np.float64))
            for key, arr in seq.debug.items():
                f.create_dataset(f"debug/{key}", data=arr)


def write_calibration_records(path: Path, rec: CalibrationRecords) -> None:
    with atomic_path(Path(path), ".h5") as tmp, h5py.File(tmp, "w") as f:
        f.attrs.update({"format_version": FORMAT_VERSION, "glove_id": rec.glove_id, "adc_max": ADC_MAX})
        f.create_dataset("taxel", data=rec.taxel.astype(np.int16))
        f.create_dataset("force", data=rec.force.astype(np.float64))
        f.create_dataset("adc", data=rec.adc.astype(np.uint16))


def write_manifest(root: Path, manifest: dict) -> None:
    manifest = {"format_version": FORMAT_VERSION, **manifest}
    atomic_write_text(Path(root) / "manifest.json", json.dumps(manifest, indent=1, sort_keys=True))


# ---------------------------------------------------------------------------------------------
# reading and validation

class _Reader:
    def __init__(self, f: h5py.File, path: Path):
        self.f, self.path = f, path

    def fail(self, fieldname: str, msg: str):
        raise DataError(f"{self.path}: field '{fieldname}': {msg}")

    def attr(self, obj, key: str, where: str):
        if key not in obj.attrs:
            self.fail(f"{where}@{key}" if where else f"@{key}", "missing attribute")
        v = obj.attrs[key]
        return v.decode() if isinstance(v, bytes) else v

    def number(self, obj, key: str, where: str) -> float:
        v = self.attr(obj, key, where)
        try:
            out = float(v)
        except (TypeError, ValueError):
            self.fail(f"{where}@{key}" if where else f"@{key}", f"{v!r} is not a number")
        if not np.isfinite(out):
            self.fail(f"{where}@{key}" if where else f"@{key}", f"{v!r} is not finite")
        return out

    def positions(self, key: str, shape: tuple) -> np.ndarray:
        """Positions (m) within the plausible workspace (:data:`WORKSPACE_M`)."""
        x = self.array(key, shape, "f")
        if x.size and np.abs(x).max() > WORKSPACE_M:
            i = np.unravel_index(np.argmax(np.abs(x)), x.shape)
            self.fail(key, f"position {x[i]:.4g} m at index {list(map(int, i))} is outside the ±{WORKSPACE_M:g} m workspace "
                           f"(units not metres?)")
        return x

    def array(self, key: str, shape: tuple, kind: str) -> np.ndarray:
        """Read dataset ``key``; ``shape`` uses None for free dims; ``kind`` is a numpy dtype kind set."""
        if key not in self.f:
            self.fail(key, "missing")
        try:
            arr = self.f[key][()]
        except Exception as exc:  # truncated chunk, bad filter
            self.fail(key, f"unreadable ({type(exc).__name__}: {exc})")
        if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
            want = "x".join("T" if s is None else str(s) for s in shape)
            self.fail(key, f"wrong shape {arr.shape}, expected [{want}]")
        if arr.dtype.kind not in kind:
            self.fail(key, f"wrong dtype {arr.dtype}, expected kind {kind!r}")
        if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
            bad = np.argwhere(~np.isfinite(arr))[0].tolist()
            self.fail(key, f"contains NaN or inf (first at index {bad})")
        return arr

    def timestamps(self, key: str, rate: float, tol: float) -> np.ndarray:
        t = self.array(key, (None,), "f")
        if len(t) < 2:
            self.fail(key, "needs at least 2 samples")
        dt = np.diff(t)
        if np.any(dt <= 0):
            i = int(np.flatnonzero(dt <= 0)[0])
            self.fail(key, f"timestamps not strictly increasing at index {i + 1} ({t[i]:.6f} -> {t[i + 1]:.6f})")
        measured = 1.0 / np.median(dt)
        if abs(measured - rate) > tol * rate:
            self.fail(key, f"rate {measured:.2f} Hz outside {rate:g} Hz ± {100 * tol:.0f}%")
        return t

    def quats(self, key: str, n: int) -> np.ndarray:
        q = self.array(key, (n, 4), "f")
        err = np.abs(np.linalg.norm(q, axis=-1) - 1.0)
        if np.any(err > QUAT_TOLERANCE):
            i = int(np.argmax(err))
            self.fail(key, f"non-unit quaternion at frame {i} (|q| = {np.linalg.norm(q[i]):.4f})")
        return q


def _open(path: Path, what: str = "file") -> tuple[h5py.File, _Reader, str]:
    """Open a format file for reading and check its version (errors name the file)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: {what} does not exist")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise DataError(f"{path}: corrupt or truncated HDF5 file ({exc})") from exc
    r = _Reader(f, path)
    version = str(r.attr(f, "format_version", ""))
    if version not in SUPPORTED_VERSIONS:
        f.close()
        r.fail("@format_version", f"unknown format version {version!r} (supported: {SUPPORTED_VERSIONS})")
    return f, r, version


def read_sequence(path: Path, known_objects=None) -> Sequence:
    """Read and validate one sequence file. ``known_objects``: names from the manifest, if any."""
    path = Path(path)
    f, r, version = _open(path)
    try:
        with f:
            return _read_sequence(f, r, version, known_objects)
    except DataError:
        raise
    except (OSError, KeyError, RuntimeError, ValueError, TypeError) as exc:  # a damaged object header or dataset
        raise DataError(f"{path}: unreadable HDF5 content ({type(exc).__name__}: {exc})") from exc


def _read_sequence(f, r: _Reader, version: str, known_objects) -> Sequence:
    kin_rate = r.number(f, "kin_rate_hz", "")
    tac_rate = r.number(f, "tactile_rate_hz", "")
    t = r.timestamps("time", kin_rate, RATE_TOLERANCE["kinematics"])
    if abs(kin_rate - KIN_RATE_HZ) > RATE_TOLERANCE["kinematics"] * KIN_RATE_HZ:
        r.fail("@kin_rate_hz", f"{kin_rate} Hz is not the format's ~{KIN_RATE_HZ:g} Hz")
    if abs(tac_rate - TACTILE_RATE_HZ) > RATE_TOLERANCE["tactile"] * TACTILE_RATE_HZ:
        r.fail("@tactile_rate_hz", f"{tac_rate} Hz is not the format's ~{TACTILE_RATE_HZ:g} Hz")
    n = len(t)
    if "hands" not in f or not len(f["hands"]):
        r.fail("hands", "missing (need at least one of right/left)")
    hands = {}
    for side in f["hands"]:
        if side not in SIDES:
            r.fail(f"hands/{side}", f"unknown hand (expected one of {SIDES})")
        p = f"hands/{side}"
        tt = r.timestamps(f"{p}/tactile_time", tac_rate, RATE_TOLERANCE["tactile"])
        adc = r.array(f"{p}/tactile_adc", (len(tt), L.NUM_CELLS), "ui")
        if adc.size and (adc.min() < 0 or adc.max() > ADC_MAX):
            r.fail(f"{p}/tactile_adc", f"values outside 0..{ADC_MAX}")
        hands[side] = HandStream(
            keypoints=r.positions(f"{p}/keypoints", (n, NUM_KEYPOINTS, 3)),
            wrist_pos=r.positions(f"{p}/wrist_pos", (n, 3)),
            wrist_quat=r.quats(f"{p}/wrist_quat", n),
            tactile_time=tt, tactile_adc=adc,
            calibration_id=str(r.attr(f[p], "calibration_id", p)),
        )
    objects = {}
    for name in f.get("objects", {}):
        if known_objects is not None and name not in known_objects:
            r.fail(f"objects/{name}", "unknown object (not in the dataset manifest)")
        objects[name] = ObjectTrack(r.positions(f"objects/{name}/pos", (n, 3)),
                                    r.quats(f"objects/{name}/quat", n))
    if "annotations" not in f:
        r.fail("annotations", "missing")
    a = f["annotations"]
    side_code = str(r.attr(a, "side", "annotations"))
    if side_code not in SIDE_CODE:
        r.fail("annotations@side", f"must be one of {tuple(SIDE_CODE)}, got {side_code!r}")
    if set(SIDE_CODE[side_code]) != set(hands):
        r.fail("annotations@side", f"{side_code} does not match the hands present {sorted(hands)}")
    names = [x.decode() if isinstance(x, bytes) else str(x) for x in r.array("annotations/phase_name", (None,), "OSU")]
    starts = r.array("annotations/phase_start", (len(names),), "f")
    ends = r.array("annotations/phase_end", (len(names),), "f")
    if np.any(ends < starts):
        r.fail("annotations/phase_end", "a phase ends before it starts")
    ann = Annotations(str(r.attr(a, "task_id", "annotations")), side_code,
                      str(r.attr(a, "description", "annotations")),
                      [(nm, float(s), float(e)) for nm, s, e in zip(names, starts, ends)])
    debug = {}
    if "debug" in f:
        f["debug"].visititems(lambda k, v: debug.__setitem__(k, v[()]) if isinstance(v, h5py.Dataset) else None)
    return Sequence(str(r.attr(f, "sequence_id", "")), t, hands, objects, ann,
                    str(r.attr(f, "subject", "")), r.number(f, "hand_scale", ""),
                    kin_rate, tac_rate, version, debug)


def read_calibration_records(path: Path) -> CalibrationRecords:
    f, r, _ = _open(Path(path), "calibration file")
    with f:
        taxel = r.array("taxel", (None,), "iu").astype(int)
        rec = CalibrationRecords(str(r.attr(f, "glove_id", "")), taxel,
                                 r.array("force", (len(taxel),), "f"), r.array("adc", (len(taxel),), "iu"))
    try:
        rec.validate(str(path))
    except ValueError as exc:
        raise DataError(str(exc)) from exc
    return rec

"""``TactiDexDataset``: a lazy, validating view of a TactiDex-format dataset root."""

from __future__ import annotations

import json
import math
from functools import cached_property
from pathlib import Path

from ..sim.objects import scaled_mesh_file
from .align import CONTROL_RATE_HZ, AlignedSequence, align
from .calibration import METHODS, Calibration, fit_calibration
from .format import SUPPORTED_VERSIONS, DataError, Sequence, read_calibration_records, read_sequence

SPLITS = ("train", "eval")


class TactiDexDataset:
    """Sequences of a dataset root. Opening reads only ``manifest.json``; sequences load on access.

    ``ds[i]`` or ``ds["<sequence id>"]`` returns a validated :class:`~.format.Sequence` (numpy arrays).
    """

    def __init__(self, root: str | Path, split: str | None = None):
        self.root = Path(root)
        path = self.root / "manifest.json"
        if not path.is_file():
            raise DataError(f"{path}: dataset manifest does not exist")
        try:
            self.manifest = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise DataError(f"{path}: manifest is not valid JSON ({exc})") from exc
        version = self.manifest.get("format_version")
        if version not in SUPPORTED_VERSIONS:
            raise DataError(f"{path}: field 'format_version': unknown format version {version!r}")
        for key in ("sequences", "objects", "calibrations"):
            if key not in self.manifest:
                raise DataError(f"{path}: field '{key}': missing")
        _check_manifest(self.manifest, path)
        if split is not None and split not in SPLITS:
            raise DataError(f"{path}: unknown split {split!r}; choose one of {SPLITS}")
        self.split = split
        self.entries = [e for e in self.manifest["sequences"] if split is None or e.get("split") == split]
        self._index = {e["id"]: i for i, e in enumerate(self.entries)}
        self._calibrations: dict[tuple[str, str], Calibration] = {}
        self._volumes: dict[str, float] = {}  # m³ per density-given object (its mesh loaded once)

    def __len__(self) -> int:
        return len(self.entries)

    def __iter__(self):
        for i in range(len(self)):
            yield self[i]

    def __getitem__(self, key: int | str) -> Sequence:
        entry = self.entry(key)
        return read_sequence(self.root / entry["file"], known_objects=self.objects)

    def entry(self, key: int | str) -> dict:
        if isinstance(key, str):
            if key not in self._index:
                raise KeyError(f"{self.root}: no sequence {key!r} in split {self.split!r}")
            key = self._index[key]
        return self.entries[key]

    @property
    def ids(self) -> list[str]:
        return [e["id"] for e in self.entries]

    @cached_property
    def objects(self) -> dict[str, dict]:
        return self.manifest["objects"]

    def object_mesh(self, name: str) -> Path:
        """The object's mesh at its manifest ``scale`` (the file itself at scale 1, else a scaled copy in the
        cache: :func:`~tactiskill.sim.objects.scaled_mesh_file`)."""
        if name not in self.objects:
            raise DataError(f"{self.root / 'manifest.json'}: unknown object {name!r}")
        obj = self.objects[name]
        return scaled_mesh_file(self.root / obj["mesh"], _object_numbers(name, obj), label=f"object {name!r}")

    def object_mass(self, name: str) -> float:
        """The object's mass (kg): the manifest's ``mass``, or its ``density`` (kg/m³) times the volume of
        the mesh at its manifest scale."""
        obj = self.objects.get(name)
        if obj is None:
            raise DataError(f"{self.root / 'manifest.json'}: unknown object {name!r}")
        _object_numbers(name, obj)
        if "mass" in obj:
            return float(obj["mass"])
        if name not in self._volumes:
            from ..sim.objects import load_mesh

            self._volumes[name] = float(load_mesh(self.object_mesh(name), label=f"object {name!r}").volume)
        return float(obj["density"]) * self._volumes[name]

    def calibration(self, glove_id: str, method: str = "piezo") -> Calibration:
        """The fitted finger-wise calibration of one glove (cached per method)."""
        if method not in METHODS:
            raise ValueError(f"calibration.method must be one of {METHODS}, got {method!r}")
        key = (glove_id, method)
        if key not in self._calibrations:
            files = self.manifest["calibrations"]
            if glove_id not in files:
                raise DataError(f"{self.root / 'manifest.json'}: field 'calibrations': no glove {glove_id!r}")
            rec = read_calibration_records(self.root / files[glove_id])
            self._calibrations[key] = fit_calibration(rec, method)
        return self._calibrations[key]

    def aligned(self, key: int | str, rate: float = CONTROL_RATE_HZ, method: str = "piezo",
                tau: float = 0.3) -> AlignedSequence:
        return self.align_sequence(self[key], rate, method, tau)

    def align_sequence(self, seq: Sequence, rate: float = CONTROL_RATE_HZ, method: str = "piezo",
                       tau: float = 0.3) -> AlignedSequence:
        """:func:`~.align.align` with this dataset's fitted glove calibrations."""
        cals = {h.calibration_id: self.calibration(h.calibration_id, method) for h in seq.hands.values()}
        return align(seq, cals, rate, tau)

    def validate(self) -> int:
        """Check every sequence, mesh and calibration, and that the manifest agrees with the files; raise one
        DataError listing all problems."""
        from ..sim.objects import MeshError, load_mesh

        where = self.root / "manifest.json"
        problems = []
        for name, obj in self.objects.items():
            try:
                scale = _object_numbers(name, obj)
                load_mesh(self.root / obj["mesh"], scale, label=f"object {name!r}")
            except (MeshError, DataError, KeyError, ValueError) as exc:
                problems.append(f"{where}: {exc}")
        for glove in self.manifest["calibrations"]:
            try:
                self.calibration(glove)
            except (DataError, ValueError) as exc:
                problems.append(str(exc))
        for e in self.entries:
            try:
                seq = read_sequence(self.root / e["file"], known_objects=self.objects)
                if e.get("split") not in SPLITS:
                    raise DataError(f"{where}: sequence {e['id']}: field 'split' must be one of {SPLITS}")
                for key, value in (("id", seq.sequence_id), ("num_frames", len(seq.time)), ("side", seq.annotations.side),
                                   ("task", seq.annotations.task_id), ("subject", seq.subject),
                                   ("objects", sorted(seq.objects)), ("duration_s", float(seq.time[-1] - seq.time[0]))):
                    if key not in e:
                        continue
                    given = sorted(e[key]) if key == "objects" and isinstance(e[key], list) else e[key]
                    same = (abs(float(given) - value) <= 1e-3 if key == "duration_s" and isinstance(given, int | float)
                            else given == value)
                    if not same:
                        raise DataError(f"{where}: sequence {e['id']}: field '{key}' is {e[key]!r} but "
                                        f"{self.root / e['file']} has {value!r}")
                for side, h in seq.hands.items():
                    if h.calibration_id not in self.manifest["calibrations"]:
                        raise DataError(f"{self.root / e['file']}: field 'hands/{side}@calibration_id': "
                                        f"unknown glove {h.calibration_id!r}")
            except DataError as exc:
                problems.append(str(exc))
        if problems:
            raise DataError(f"{len(problems)} problem(s) in {self.root}:\n  " + "\n  ".join(problems))
        return len(self.entries)


def _check_manifest(m: dict, path: Path) -> None:
    """The manifest's structure: ``sequences`` a list of entries with a string ``id`` and ``file`` (ids unique),
    ``objects`` and ``calibrations`` mappings; each error names the field."""
    if not isinstance(m["sequences"], list):
        raise DataError(f"{path}: field 'sequences' must be a list of entries, got {type(m['sequences']).__name__}")
    for key in ("objects", "calibrations"):
        if not isinstance(m[key], dict):
            raise DataError(f"{path}: field '{key}' must be a mapping, got {type(m[key]).__name__}")
    seen = set()
    for k, e in enumerate(m["sequences"]):
        if not isinstance(e, dict):
            raise DataError(f"{path}: field 'sequences[{k}]' must be an entry (a mapping), got {e!r}")
        for key in ("id", "file"):
            if not isinstance(e.get(key), str) or not e.get(key):
                raise DataError(f"{path}: field 'sequences[{k}].{key}': missing or not a string")
        if e["id"] in seen:
            raise DataError(f"{path}: field 'sequences[{k}].id': duplicate id {e['id']!r}")
        seen.add(e["id"])


def _finite(name: str, key: str, value, low: float, inclusive: bool) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise DataError(f"object {name!r}: field '{key}' must be a number, got {value!r}") from None
    if not (math.isfinite(v) and (v >= low if inclusive else v > low)):
        raise DataError(f"object {name!r}: field '{key}' must be finite and {'>=' if inclusive else '>'} {low:g}, got {value!r}")
    return v


def _object_numbers(name: str, obj: dict):
    """A manifest object's mass (finite, > 0) or density (kg/m³, finite, > 0; one of the two), friction
    (finite, >= 0, if given) and scale (finite, > 0: one number, or three for per-axis); returns the scale."""
    if "mass" in obj and "density" in obj:
        raise DataError(f"object {name!r}: give field 'mass' or field 'density', not both")
    if "density" in obj:
        _finite(name, "density", obj["density"], 0.0, False)
    else:
        _finite(name, "mass", obj.get("mass"), 0.0, False)
    if "friction" in obj:
        _finite(name, "friction", obj["friction"], 0.0, True)
    scale = obj.get("scale", 1.0)
    if isinstance(scale, list | tuple):
        if len(scale) != 3:
            raise DataError(f"object {name!r}: field 'scale' must be one number or three, got {scale!r}")
        return [_finite(name, "scale", v, 0.0, False) for v in scale]
    return _finite(name, "scale", scale, 0.0, False)

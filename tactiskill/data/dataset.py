"""``TactiDexDataset``: a lazy, validating view of a TactiDex-format dataset root."""

from __future__ import annotations

import json
from functools import cached_property
from pathlib import Path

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
        if split is not None and split not in SPLITS:
            raise DataError(f"{path}: unknown split {split!r}; choose one of {SPLITS}")
        self.split = split
        self.entries = [e for e in self.manifest["sequences"] if split is None or e.get("split") == split]
        self._index = {e["id"]: i for i, e in enumerate(self.entries)}
        self._calibrations: dict[tuple[str, str], Calibration] = {}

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
        if name not in self.objects:
            raise DataError(f"{self.root / 'manifest.json'}: unknown object {name!r}")
        return self.root / self.objects[name]["mesh"]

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
        """Check every sequence, mesh and calibration; raise one DataError listing all problems."""
        from ..sim.objects import MeshError, load_mesh

        problems = []
        for name, obj in self.objects.items():
            try:
                load_mesh(self.root / obj["mesh"], float(obj.get("scale", 1.0)), label=f"object {name!r}")
                if float(obj["mass"]) <= 0:
                    raise MeshError(f"object {name!r}: field 'mass' must be positive")
            except (MeshError, KeyError, ValueError) as exc:
                problems.append(f"{self.root / 'manifest.json'}: {exc}")
        for glove in self.manifest["calibrations"]:
            try:
                self.calibration(glove)
            except (DataError, ValueError) as exc:
                problems.append(str(exc))
        for e in self.entries:
            try:
                seq = read_sequence(self.root / e["file"], known_objects=self.objects)
                if e.get("split") not in SPLITS:
                    raise DataError(f"{self.root / 'manifest.json'}: sequence {e['id']}: field 'split' "
                                    f"must be one of {SPLITS}")
                for side, h in seq.hands.items():
                    if h.calibration_id not in self.manifest["calibrations"]:
                        raise DataError(f"{self.root / e['file']}: field 'hands/{side}@calibration_id': "
                                        f"unknown glove {h.calibration_id!r}")
            except DataError as exc:
                problems.append(str(exc))
        if problems:
            raise DataError(f"{len(problems)} problem(s) in {self.root}:\n  " + "\n  ".join(problems))
        return len(self.entries)

"""TactiDex data: on-disk format, validating loader, calibration, clock alignment."""

from .align import AlignedSequence, align
from .calibration import Calibration, CalibrationRecords, fit_calibration
from .dataset import TactiDexDataset
from .format import DataError, Sequence, read_sequence, write_sequence

__all__ = ["AlignedSequence", "Calibration", "CalibrationRecords", "DataError", "Sequence", "TactiDexDataset",
           "align", "fit_calibration", "read_sequence", "write_sequence"]

"""Frames/s of the retargeting stages on a synthetic sequence (stage 1 alone, and with refinement).

    python benchmarks/retarget.py [--root <dataset>] [--sequences N]
"""

from __future__ import annotations

import argparse
import time

import torch

from tactiskill.data.dataset import TactiDexDataset
from tactiskill.data.default import ensure_default_dataset
from tactiskill.retarget.process import process_sequence
from tactiskill.retarget.retarget import RetargetConfig


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--root", default=None)
    ap.add_argument("--sequences", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(1)
    ds = TactiDexDataset(args.root or ensure_default_dataset())
    ids = [e["id"] for e in ds.entries if e["side"] in ("RH", "LH")][: args.sequences]
    for refine in (False, True):
        frames, t = 0, time.perf_counter()
        for sid in ids:
            demo = process_sequence(ds, sid, RetargetConfig(refine=refine))
            frames += demo.num_frames
        dt = time.perf_counter() - t
        print(f"{'stage 1 + refinement' if refine else 'stage 1 only':<22} {frames} frames in {dt:.1f} s: "
              f"{frames / dt:.0f} frames/s ({len(ids)} single-hand sequences)")


if __name__ == "__main__":
    main()

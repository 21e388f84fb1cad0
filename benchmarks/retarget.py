"""Frames/s of the retargeting stages on synthetic sequences: stage 1 alone, with the refinement, and
with the refinement looking up every surface sample in the SDF on every iteration (no culling; the
same solution to the last bit, see ``retarget.surface._NearSet``), with the culling speed-up.

    python benchmarks/retarget.py [--root <dataset>] [--sequences N]
"""

from __future__ import annotations

import tactiskill  # noqa: F401  (first: its CPU-kernel pin must precede numpy and torch, as in a run)

import argparse
import time

import torch

from tactiskill.data.dataset import TactiDexDataset
from tactiskill.data.default import ensure_default_dataset
from tactiskill.retarget import retarget as R
from tactiskill.retarget import surface as S
from tactiskill.retarget.process import process_sequence


def run(ds, ids, cfg) -> tuple[int, float]:
    frames, t = 0, time.perf_counter()
    for sid in ids:
        frames += process_sequence(ds, sid, cfg).num_frames
    return frames, time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--root", default=None)
    ap.add_argument("--sequences", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(1)
    ds = TactiDexDataset(args.root or ensure_default_dataset())
    ids = [e["id"] for e in ds.entries if e["side"] in ("RH", "LH")][: args.sequences]
    rows = {}
    for name, cfg, cull in (("stage 1 only", R.RetargetConfig(refine=False), True),
                            ("stage 1 + refinement", R.RetargetConfig(), True),
                            ("  no sample culling", R.RetargetConfig(), False)):
        S.CULL = cull
        frames, dt = run(ds, ids, cfg)
        rows[name] = dt
        print(f"{name:<22} {frames} frames in {dt:.1f} s: {frames / dt:.0f} frames/s ({len(ids)} single-hand sequences)",
              flush=True)
    S.CULL = True
    print(f"culling speed-up of the refined run: {rows['  no sample culling'] / rows['stage 1 + refinement']:.2f}x")


if __name__ == "__main__":
    main()

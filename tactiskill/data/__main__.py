"""``python -m tactiskill.data <command>``: validate, show, layout (and generate/process as they land)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # `show --retarget` renders offscreen


def _cmd_validate(args) -> int:
    from .dataset import TactiDexDataset

    n = TactiDexDataset(args.root).validate()
    print(f"{args.root}: {n} sequences valid")
    return 0


def _cmd_show(args) -> int:
    from .dataset import TactiDexDataset
    from .show import render_sequence

    ds = TactiDexDataset(args.root)
    al = ds.aligned(args.sequence, method=args.method)
    out = Path(args.out or f"outputs/show/{args.sequence}.png")
    render_sequence(al, out, at=args.at)
    if args.retarget:
        from ..retarget.process import load_or_process
        from ..retarget.show import render_overlay

        demo, _ = load_or_process(ds, args.sequence)
        frames = None if not args.at else [int(round((t - demo.time[0]) * demo.rate_hz)) for t in args.at]
        over = render_overlay(demo, ds.root, out.with_name(out.stem + "_retarget.png"), frames)
        print(f"wrote {over} (robot posed from the processed demo; red spheres: human fingertips)")
    for side in al.hands:
        cal = ds.calibration(ds[args.sequence].hands[side].calibration_id, args.method)
        print(f"{side}: glove {cal.glove_id} ({cal.method})")
    print(f"wrote {out}")
    return 0


def _cmd_generate(args) -> int:
    from .synthetic.generate import generate_synthetic

    stats = generate_synthetic(args.root, args.num_sequences, args.seed, workers=args.workers)
    print(f"accepted {stats['accepted']} of {stats['attempts']} attempts "
          f"(rejection rate {100 * stats['rejection_rate']:.1f}%: {stats['rejected']}); "
          f"{stats['sequences_per_min']:.1f} sequences/min over {stats['wall_s']:.0f} s")
    return 0


def _cmd_process(args) -> int:
    from ..retarget.process import default_workers, process_dataset
    from ..retarget.retarget import RetargetConfig
    from .dataset import TactiDexDataset

    ds = TactiDexDataset(args.root)
    cfg = RetargetConfig(refine=not args.no_refine, keypoint_scale=args.keypoint_scale)
    rows = []
    for demo, _, _ in process_dataset(ds, cfg, ids=args.sequences, workers=args.workers or default_workers()):
        for side, q in demo.quality.items():
            rows.append((demo.sequence_id, side, q))
    print(f"{'sequence':<22}{'hand':<6}{'tip err mean/max (cm)':>24}{'max pen. (mm)':>16}{'contact consist.':>18}")
    for sid, side, q in rows:
        b, a = q["before"], q["after"]
        print(f"{sid:<22}{side:<6}{b['tip_err_mean_cm']:>6.2f}/{b['tip_err_max_cm']:<5.2f}->{a['tip_err_mean_cm']:>5.2f}/"
              f"{a['tip_err_max_cm']:<5.2f}{b['max_penetration_mm']:>7.1f}->{a['max_penetration_mm']:<6.1f}"
              f"{b['contact_consistency']:>8.2f}->{a['contact_consistency']:<5.2f}")
    if rows:
        import numpy as np

        for stage in ("before", "after"):
            m = {k: np.mean([q[stage][k] for _, _, q in rows]) for k in rows[0][2][stage]}
            mx = max(q[stage]["max_penetration_mm"] for _, _, q in rows)
            print(f"mean {stage:<6}: tip err {m['tip_err_mean_cm']:.2f} cm, penetration mean {m['max_penetration_mm']:.2f} "
                  f"mm (max {mx:.2f} mm), contact consistency {m['contact_consistency']:.3f}")
    return 0


def _cmd_layout(args) -> int:
    from .layout import draw_layout

    draw_layout(args.out)
    print(f"wrote {args.out}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tactiskill.data", description=__doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("validate", help="check a dataset root, naming every bad file and field")
    p.add_argument("root")
    p.set_defaults(fn=_cmd_validate)
    p = sub.add_parser("show", help="render a sequence to PNG")
    p.add_argument("root")
    p.add_argument("sequence")
    p.add_argument("--out", default=None)
    p.add_argument("--at", type=float, nargs="*", default=None, help="heat-map instants (s)")
    p.add_argument("--method", default="piezo", choices=("piezo", "linear"))
    p.add_argument("--retarget", action="store_true", help="also render the retargeted robot over the human")
    p.set_defaults(fn=_cmd_show)
    p = sub.add_parser("generate", help="generate a synthetic TactiDex dataset (resumable)")
    p.add_argument("root")
    p.add_argument("--num-sequences", "-n", type=int, default=36)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=None)
    p.set_defaults(fn=_cmd_generate)
    p = sub.add_parser("process", help="retarget to the Inspire hand with tactile refinement (cached)")
    p.add_argument("root")
    p.add_argument("--sequences", nargs="*", default=None)
    p.add_argument("--no-refine", action="store_true")
    p.add_argument("--keypoint-scale", type=float, default=1.0)
    p.add_argument("--workers", type=int, default=None, help="processes for uncached sequences (default: min(cores, 4))")
    p.set_defaults(fn=_cmd_process)
    p = sub.add_parser("layout", help="draw the taxel -> region figure")
    p.add_argument("--out", default="docs/taxel_layout.png")
    p.set_defaults(fn=_cmd_layout)
    args = ap.parse_args(argv)
    try:
        return args.fn(args)
    except (ValueError, KeyError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

"""``python -m tactiskill.data <command>``: validate, show, layout (and generate/process as they land)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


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
    p.set_defaults(fn=_cmd_show)
    p = sub.add_parser("generate", help="generate a synthetic TactiDex dataset (resumable)")
    p.add_argument("root")
    p.add_argument("--num-sequences", "-n", type=int, default=36)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=None)
    p.set_defaults(fn=_cmd_generate)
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

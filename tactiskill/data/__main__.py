"""``python -m tactiskill.data <command> key=value ...``: generate, validate, show, process, layout."""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path

from ..cli import arg, run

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
        over = render_overlay(demo, ds, out.with_name(out.stem + "_retarget.png"), frames)
        print(f"wrote {over} (robot posed from the processed demo; red spheres: human fingertips)")
    for side in al.hands:
        cal = ds.calibration(ds[args.sequence].hands[side].calibration_id, args.method)
        print(f"{side}: glove {cal.glove_id} ({cal.method})")
    print(f"wrote {out}")
    return 0


def _cmd_generate(args) -> int:
    from .synthetic.generate import generate_synthetic

    stats = generate_synthetic(args.root, args.num_sequences, args.seed, workers=args.workers, holdout=args.holdout,
                               balance=args.balance, version=args.version)
    print(f"accepted {stats['accepted']} of {stats['attempts']} attempts "
          f"(rejection rate {100 * stats['rejection_rate']:.1f}%: {stats['rejected']}); "
          f"{stats['sequences_per_min']:.1f} sequences/min over {stats['wall_s']:.0f} s")
    return 0


def _cmd_process(args) -> int:
    from ..retarget.grasp import feasible_share
    from ..retarget.process import default_workers, process_dataset
    from ..retarget.retarget import RetargetConfig
    from .dataset import TactiDexDataset

    ds = TactiDexDataset(args.root)
    extra = {k: getattr(args, k) for k in ("segment_weight", "transfer_weight") if getattr(args, k) is not None}
    cfg = RetargetConfig(refine=args.refine, keypoint_scale=args.keypoint_scale, **extra)
    rows, grasps, unreported = [], [], []
    for demo, _, _ in process_dataset(ds, cfg, ids=args.sequences, workers=args.workers or default_workers()):
        rows += [(demo.sequence_id, side, q) for side, q in demo.quality.items()]
        for name, g in demo.grasp.items():
            if g["after"]["lift_frames"]:
                share = {k: feasible_share(g[k], demo.objects[name].mass) for k in g}
                grasps.append((demo.sequence_id, name, share, g["after"]["lift_frames"]))
        if not demo.grasp:
            unreported.append(demo.sequence_id)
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
    if grasps:
        print(f"{'sequence':<22}{'object':<14}{'lift frames':>12}{'grasp holds 1.2 m g (share of lift frames)':>45}")
        for sid, name, share, frames in grasps:
            print(f"{sid:<22}{name:<14}{frames:>12}{share['before']:>33.2f} -> {share['after']:.2f}")
        good = sum(share["after"] >= 0.9 for _, _, share, _ in grasps)
        print(f"grasps that hold in >= 90% of their lift frames: {good}/{len(grasps)}")
    if unreported:
        print(f"no grasp report for {', '.join(unreported)} (cached before the report existed, or the sparse collision "
              "model; delete the cache entry to recompute)")
    return 0


def _cmd_add_object(args) -> int:
    from .add_object import add_object

    scale = 1.0 if not args.scale else args.scale[0] if len(args.scale) == 1 else args.scale
    rep = add_object(args.root, args.mesh, args.name, scale, args.mass, args.density, args.friction, args.preview)
    ext, d = rep["extent_mm"], rep["drop"]
    print(f"{rep['name']}: {ext[0]:.1f} x {ext[1]:.1f} x {ext[2]:.1f} mm, {rep['volume_cm3']:.2f} cm^3, "
          f"{1000 * rep['mass_kg']:.1f} g, {rep['convex_parts']} convex parts")
    print(f"drop test: settled after {d['seconds']:.1f} s ({100 * d['speed']:.2f} cm/s, {d['spin']:.3f} rad/s, "
          f"{1000 * d['lowest']:+.1f} mm from the table top, tilted {d['tilt_deg']:.1f} deg, "
          f"{1000 * d['drift']:.1f} mm from where it was dropped)")
    print(f"wrote {args.root / rep['entry']['mesh']}, the manifest entry {rep['entry']} and {rep['preview']}")
    return 0


def _cmd_layout(args) -> int:
    from .layout import draw_layout

    draw_layout(args.out)
    print(f"wrote {args.out}")
    return 0


@dataclass
class ValidateArgs:
    root: Path = arg("dataset root")


@dataclass
class ShowArgs:
    root: Path = arg("dataset root")
    sequence: str = arg("sequence id")
    out: Path | None = arg("PNG path (default outputs/show/<sequence>.png)", None)
    at: list[float] | None = arg("heat-map instants in s, e.g. at=[1.0,2.5]", None)
    method: str = arg("calibration: piezo | linear", "piezo")
    retarget: bool = arg("also render the retargeted robot over the human", False)


@dataclass
class GenerateArgs:
    root: Path = arg("output dataset root (resumable)")
    num_sequences: int = arg("accepted sequences to generate", 36)
    seed: int = arg("generator seed", 0)
    workers: int | None = arg("processes (null: min(cores, 4))", None)
    holdout: int | None = arg("sequences in the eval split (null: ~10% of each of RH, LH, BiH)", None)
    balance: bool = arg("a third of the sequences from each of RH, LH, BiH (false: in the order accepted)", False)
    version: int = arg("synthetic data version (4: the current; 3: the egg on its pole, as the benchmark was made)", 4)


@dataclass
class ProcessArgs:
    root: Path = arg("dataset root")
    sequences: list[str] | None = arg("sequence ids (null: all)", None)
    refine: bool = arg("the tactile-constrained refinement", True)
    segment_weight: float | None = arg("attraction of the pressing palm / proximal links (null: the default; 0: pads only)",
                                       None)
    transfer_weight: float | None = arg("pull of pressing pads / links onto the human's contact points (null: the "
                                        "default; 0: none)", None)
    keypoint_scale: float = arg("human keypoint scale about the wrist", 1.0)
    workers: int | None = arg("processes for uncached sequences (null: min(cores, 4))", None)


@dataclass
class AddObjectArgs:
    root: Path = arg("dataset root")
    mesh: Path = arg("mesh file (OBJ, STL, PLY, GLB)")
    name: str = arg("object name (letters, digits, '_', '-')")
    scale: list[float] | None = arg("mesh units to metres: one number, or three (per axis), e.g. scale=0.001 (null: 1)",
                                    None)
    mass: float | None = arg("mass in kg (or density=)", None)
    density: float | None = arg("density in kg/m^3 (or mass=)", None)
    friction: float | None = arg("friction coefficient (null: 1.0)", None)
    preview: Path | None = arg("PNG path (null: <root>/objects/<name>_preview.png)", None)


@dataclass
class LayoutArgs:
    out: Path = arg("PNG path", Path("docs/taxel_layout.png"))


COMMANDS = {
    "validate": (ValidateArgs, _cmd_validate, "check a dataset root, naming every bad file and field"),
    "show": (ShowArgs, _cmd_show, "render a sequence (heat maps, forces, trajectories) to PNG"),
    "generate": (GenerateArgs, _cmd_generate, "generate a synthetic TactiDex dataset (resumable)"),
    "process": (ProcessArgs, _cmd_process, "retarget to the Inspire hand with tactile refinement (cached)"),
    "layout": (LayoutArgs, _cmd_layout, "draw the taxel -> region figure"),
    "add-object": (AddObjectArgs, _cmd_add_object, "check, decompose, preview and drop-test a mesh; add it to a dataset"),
}


def main(argv=None) -> int:
    def guarded(fn):
        def call(args):
            try:
                return fn(args)
            except (ValueError, KeyError, FileNotFoundError) as exc:
                print(f"error: {exc}", file=sys.stderr)
                return 2
        return call

    return run("python -m tactiskill.data", __doc__, {k: (c, guarded(f), h) for k, (c, f, h) in COMMANDS.items()}, argv)


if __name__ == "__main__":
    sys.exit(main())

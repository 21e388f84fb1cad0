"""``python -m tactiskill.deploy <command> key=value ...``: export | play | sim.

    python -m tactiskill.deploy export run=<run dir> sequence=<id> [out=<file.npz>]
    python -m tactiskill.deploy play file=<file.npz> [port=/dev/ttyUSB0] [execute=true] [rate=60] [max_step=50]
    python -m tactiskill.deploy sim                      # a simulated hand on a pty; prints its port
"""

from __future__ import annotations

import logging
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from ..cli import arg, run


@dataclass
class ExportArgs:
    run: Path = arg("a trained run directory")
    sequence: str = arg("the sequence to roll out and export")
    out: Path | None = arg("output .npz (default <run>/deploy/<sequence>.npz)", None)


@dataclass
class PlayArgs:
    file: Path = arg("an exported .npz of hand commands")
    port: str | None = arg("serial port of the hand (needed with execute=true)", None)
    execute: bool = arg("send to the hand (false: a dry run that prints the frames)", False)
    rate: float | None = arg("Hz (null: the file's command rate)", None)
    max_step: int = arg("largest command change per step", 50)
    hand_id: int = arg("the hand's protocol id", 1)
    log: Path | None = arg("CSV log (null: <file>.play.csv)", None)


@dataclass
class SimArgs:
    pass


def _export(a: ExportArgs) -> int:
    from .export import export

    out = export(a.run, a.sequence, a.out)
    print(f"wrote {out}, {out.with_suffix('.json')} and {out.with_suffix('.png')}")
    return 0


def _play(a: PlayArgs) -> int:
    from .player import load_commands, play
    from .transport import SerialHand

    cmds, rate = load_commands(a.file)
    if a.execute and not a.port:
        print("error: play: execute=true needs port=<serial port>", file=sys.stderr)
        return 2
    hand = SerialHand(a.port, hand_id=a.hand_id) if a.execute else None
    try:
        res = play(cmds, a.rate or rate, hand, a.max_step, Path(a.log or a.file.with_suffix(".play.csv")))
    finally:
        if hand is not None:
            hand.close()
    print(f"play: {res['status']}: {res['steps']}/{res['total']} steps in {res['seconds']:.1f} s, "
          f"{res['clamped']} values clamped")
    return 0


def _sim(_: SimArgs) -> int:
    from .sim_hand import SimulatedHand

    sim = SimulatedHand()
    print(f"simulated Inspire hand on {sim.port} (Ctrl-C to stop)", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        sim.close()
    return 0


COMMANDS = {"export": (ExportArgs, _export, "roll a trained policy out and export Inspire commands + wrist deltas"),
            "play": (PlayArgs, _play, "stream an exported file to a hand (rate-limited; dry run by default)"),
            "sim": (SimArgs, _sim, "a simulated Inspire hand on a pty")}


def main(argv=None) -> int:
    logging.basicConfig(level=logging.INFO, format="[%(asctime)s][%(name)s] %(message)s")
    return run("python -m tactiskill.deploy", __doc__, COMMANDS, argv)


if __name__ == "__main__":
    sys.exit(main())

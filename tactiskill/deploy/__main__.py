"""``python -m tactiskill.deploy <command> key=value ...``: export | play | sim.

    python -m tactiskill.deploy export run=<run dir> sequence=<id> [out=<file.npz>]
    python -m tactiskill.deploy play file=<file.npz> [port=/dev/ttyUSB0] [execute=true] [rate=60] [max_step=50]
    python -m tactiskill.deploy sim                      # a simulated hand on a pty; prints its port
"""

from __future__ import annotations

import json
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

    from .retarget import format_report

    out = export(a.run, a.sequence, a.out)
    for side, rep in json.loads(out.with_suffix(".json").read_text())["retarget"].items():
        print(format_report(side, rep))
    print(f"wrote {out}, {out.with_suffix('.json')} and {out.with_suffix('.png')}")
    return 0


def _play(a: PlayArgs) -> int:
    from .player import check_play, load_commands, play
    from .transport import DeviceError, SerialHand

    try:  # every argument and the whole file are checked before the port is opened
        cmds, file_rate = load_commands(a.file)
        rate, max_step, hand_id = check_play(file_rate if a.rate is None else a.rate, a.max_step, a.hand_id)
        if a.execute and not a.port:
            raise ValueError("play: execute=true needs port=<serial port>")
        hand = SerialHand(a.port, hand_id=hand_id) if a.execute else None
    except (ValueError, FileNotFoundError, DeviceError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"play: {len(cmds)} frames at {rate:g} Hz to hand {hand_id}{'' if a.execute else ' (dry run)'}", flush=True)
    try:
        res = play(cmds, rate, hand, max_step, Path(a.log or a.file.with_suffix(".play.csv")), hand_id=hand_id)
    except DeviceError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    finally:
        if hand is not None:
            hand.close()
    print(f"play: {res['status']}: {res['steps']}/{res['total']} steps in {res['seconds']:.1f} s, "
          f"{res['limited']} values rate-limited")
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

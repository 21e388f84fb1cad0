"""``python -m tactiskill.deploy``: export | play | sim.

    python -m tactiskill.deploy export run=<run dir> sequence=<id> [out=<file.npz>]
    python -m tactiskill.deploy play <file.npz> [--port /dev/ttyUSB0] [--execute] [--rate 60] [--max-step 50]
    python -m tactiskill.deploy sim                      # a simulated hand on a pty; prints its port
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path


def _kv(args: list[str], known: tuple[str, ...]) -> dict:
    out = {}
    for a in args:
        k, sep, v = a.partition("=")
        if not sep or k not in known:
            raise SystemExit(f"export: expected {', '.join(k + '=' for k in known)}; got {a!r}")
        out[k] = v
    return out


def main(argv=None) -> None:
    logging.basicConfig(level=logging.INFO, format="[%(asctime)s][%(name)s] %(message)s")
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] not in ("export", "play", "sim"):
        raise SystemExit(__doc__)
    cmd, rest = argv[0], argv[1:]
    if cmd == "export":
        from .export import export

        kv = _kv(rest, ("run", "sequence", "out"))
        if "run" not in kv or "sequence" not in kv:
            raise SystemExit("export: run=<run dir> and sequence=<id> are required")
        out = export(Path(kv["run"]), kv["sequence"], Path(kv["out"]) if "out" in kv else None)
        print(f"wrote {out}, {out.with_suffix('.json')} and {out.with_suffix('.png')}")
    elif cmd == "play":
        from .player import load_commands, play
        from .transport import SerialHand

        ap = argparse.ArgumentParser(prog="python -m tactiskill.deploy play")
        ap.add_argument("file")
        ap.add_argument("--port", default=None)
        ap.add_argument("--execute", action="store_true", help="send to the hand (default: dry run)")
        ap.add_argument("--rate", type=float, default=None, help="Hz (default: the file's command rate)")
        ap.add_argument("--max-step", type=int, default=50, help="largest command change per step")
        ap.add_argument("--hand-id", type=int, default=1)
        ap.add_argument("--log", default=None, help="CSV log (default: <file>.play.csv)")
        a = ap.parse_args(rest)
        cmds, rate = load_commands(a.file)
        if a.execute and not a.port:
            raise SystemExit("play: --execute needs --port")
        hand = SerialHand(a.port, hand_id=a.hand_id) if a.execute else None
        try:
            res = play(cmds, a.rate or rate, hand, a.max_step, Path(a.log or Path(a.file).with_suffix(".play.csv")))
        finally:
            if hand is not None:
                hand.close()
        print(f"play: {res['status']}: {res['steps']}/{res['total']} steps in {res['seconds']:.1f} s, "
              f"{res['clamped']} values clamped")
    else:
        from .sim_hand import SimulatedHand

        sim = SimulatedHand()
        print(f"simulated Inspire hand on {sim.port} (Ctrl-C to stop)", flush=True)
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            sim.close()


if __name__ == "__main__":
    main()

"""``generate_synthetic``: a TactiDex-format dataset from physically simulated demonstrations.

Per sequence (deterministic for ``(seed, index)``): pick a task, side, subject and object; plan the
script; simulate at 480 Hz; reject it if the object is never grasped, is dropped or slips; then write
what the sensors would have seen: 120 Hz mocap keypoints, wrist and object poses with sub-millimetre
noise, and 17 Hz (jittered) raw 162-cell glove ADC from the piezoresistive model fed with the
simulated taxel forces. The simulated truth goes to ``debug/``. Sequences are written atomically;
a rerun skips the ones already on disk, so a killed run resumes without redoing or corrupting them.
"""

from __future__ import annotations

import json
import logging
import os
import time
from concurrent.futures import as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...sim import geometry as G
from ...workers import process_pool
from .. import layout as L
from ..calibration import CalibrationRecords
from ..format import (
    Annotations,
    HandStream,
    ObjectTrack,
    Sequence,
    write_calibration_records,
    read_sequence,
    write_manifest,
    write_sequence,
)
from ..glove import GloveModel, press_protocol
from . import tasks as T
from .checks import make_checker
from .grasps import NUM_SUBJECTS, SUBJECT_SCALES
from .objects import DATA_VERSION, catalog
from .script import run
from .sim import DemoSim

log = logging.getLogger(__name__)
GLOVES = {"right": "glove_R01", "left": "glove_L01"}
MOCAP_NOISE_M = 0.0003
TACTILE_JITTER_S = 0.004
EVAL_FRACTION = 0.1


@dataclass
class Outcome:
    index: int
    sequence_id: str | None
    entry: dict | None
    reason: str | None
    seconds: float


def task_for(index: int) -> tuple[str, str]:
    """Task and side of sequence ``index``: 2/3 single-hand (right and left), 1/3 bimanual."""
    k = index % 9
    if k < 6:
        return T.SINGLE_TASKS[k], ("right" if (index // 9) % 2 == 0 else "left")
    return T.BIMANUAL_TASKS[k - 6], "both"


def configuration(index: int) -> str:
    """RH, LH or BiH: the configuration of sequence ``index`` (:func:`task_for`)."""
    return {"right": "RH", "left": "LH", "both": "BiH"}[task_for(index)[1]]


def _quota(n: int) -> dict[str, int]:
    """``n`` sequences shared out over RH, LH and BiH as evenly as they go (the remainder to RH, then LH)."""
    return {c: n // 3 + (i < n % 3) for i, c in enumerate(("RH", "LH", "BiH"))}


def _glove(side: str, seed: int) -> GloveModel:
    return GloveModel.sample(L.NUM_CELLS, np.random.default_rng([seed, 7, 0 if side == "right" else 1]))


def generate_one(root: Path, index: int, seed: int, version: int = DATA_VERSION) -> Outcome:
    t0 = time.perf_counter()
    rng = np.random.default_rng([seed, index])
    task, side = task_for(index)
    subject = int(rng.integers(NUM_SUBJECTS))
    scale = float(SUBJECT_SCALES[subject])
    seq_id = f"{task}_{index:05d}"
    try:
        plan = T.plan(task, rng, scale, "right" if side == "both" else side, variant=index // 9 + seed, version=version)
        sim = DemoSim(plan.sides, plan.objects, scale, plan.hand_init)
        phases, reason = run(sim, plan.program, make_checker(sim, plan))
    except LookupError:
        return Outcome(index, None, None, "no_grasp", time.perf_counter() - t0)
    except FloatingPointError:
        return Outcome(index, None, None, "blowup", time.perf_counter() - t0)
    if reason is None:
        reason = _final_check(sim, plan)
    if reason is not None:
        return Outcome(index, None, None, reason, time.perf_counter() - t0)
    seq = to_sequence(sim, plan, phases, seq_id, subject, scale, seed, rng)
    write_sequence(root / "sequences" / f"{seq_id}.h5", seq)
    return Outcome(index, seq_id, _entry(seq, task), None, time.perf_counter() - t0)


def _entry(seq: Sequence, task: str) -> dict:
    return {"id": seq.sequence_id, "file": f"sequences/{seq.sequence_id}.h5", "side": seq.annotations.side,
            "task": task, "objects": list(seq.objects), "subject": seq.subject, "num_frames": len(seq.time),
            "duration_s": float(seq.time[-1] - seq.time[0])}


def _finished(root: Path, outcomes: dict[int, dict]) -> bool:
    """Add to ``outcomes`` the sequences on disk that it lacks (a run killed between a sequence's atomic
    write and the state update), read back so a resumed run does not redo them; True if any was added."""
    added = False
    for path in (root / "sequences").glob("*_[0-9][0-9][0-9][0-9][0-9].h5"):
        index = int(path.stem[-5:])
        task, _ = task_for(index)
        if index not in outcomes and path.stem == f"{task}_{index:05d}":
            outcomes[index] = {"entry": _entry(read_sequence(path), task), "reason": None, "seconds": 0.0}
            added = True
    return added


def _final_check(sim: DemoSim, plan: T.TaskPlan) -> str | None:
    rec = sim.rec
    if plan.task == "press":
        f = np.array(rec.taxel_force[plan.sides[0]])[:, L.finger_taxels("index")].sum(1)
        return None if f.max() > 1.0 else "never_grasped"
    if plan.lift > 0:
        for name in plan.must_lift():
            z = np.array(rec.obj_pos[name])[:, 2]
            if z.max() - z[0] < 0.5 * plan.lift:
                return "dropped"
    return None


def to_sequence(sim: DemoSim, plan: T.TaskPlan, phases, seq_id, subject, scale, seed, rng) -> Sequence:
    rec = sim.rec
    t = np.asarray(rec.time) + 0.5 / 120.0
    n = len(t)
    hands, debug = {}, {}
    for side in plan.sides:
        kp = np.asarray(rec.keypoints[side]) + rng.normal(0, MOCAP_NOISE_M, (n, 21, 3))
        wp = np.asarray(rec.wrist_pos[side]) + rng.normal(0, MOCAP_NOISE_M * 0.7, (n, 3))
        wq = G.normalize(np.asarray(rec.wrist_quat[side]) + rng.normal(0, 5e-4, (n, 4)))
        k = int(np.floor((t[-1] - t[0]) * 17.0)) - 1
        tt = t[0] + 0.02 + np.arange(k) / 17.0 + rng.uniform(-TACTILE_JITTER_S, TACTILE_JITTER_S, k)
        force = np.asarray(rec.taxel_force[side])
        f_tac = np.stack([np.interp(tt, t, force[:, c]) for c in range(L.NUM_CELLS)], 1)
        glove = _glove(side, seed)
        adc = glove.simulate(f_tac, np.diff(tt, prepend=tt[0] - 1 / 17.0), rng)[:, L.PRESSURE]
        raw = np.zeros((k, L.NUM_CELLS), np.uint16)
        raw[:, L.PRESSURE] = adc
        flex = np.asarray(rec.flex[side])
        for fi in range(5):  # bend sensors: a flexion cue, 6 cells per channel
            bend = np.interp(tt, t, flex[:, fi])
            raw[:, L.BEND[6 * fi:6 * fi + 6]] = np.clip(600 + 1500 * bend + rng.normal(0, 4, k), 0, 4095)[:, None]
        hands[side] = HandStream(kp.astype(np.float32), wp, wq, tt, raw, GLOVES[side])
        debug[f"{side}/taxel_force"] = f_tac
        debug[f"{side}/finger_force"] = np.stack([f_tac[:, L.finger_taxels(f)].sum(1) for f in L.FINGERS], 1)
    objects = {}
    for name in sim.objects:
        op = np.asarray(rec.obj_pos[name]) + rng.normal(0, MOCAP_NOISE_M * 0.7, (n, 3))
        oq = G.normalize(np.asarray(rec.obj_quat[name]) + rng.normal(0, 5e-4, (n, 4)))
        objects[name] = ObjectTrack(op, oq)
    code = {("right",): "RH", ("left",): "LH", ("right", "left"): "BiH"}[tuple(plan.sides)]
    ann = Annotations(plan.task, code, plan.description,
                      [(p, float(a + t[0]), float(b + t[0])) for p, a, b in phases])
    return Sequence(seq_id, t, hands, objects, ann, f"s{subject:02d}", scale, debug=debug)


def write_static_files(root: Path, seed: int, version: int = DATA_VERSION) -> dict:
    """Object meshes (as data ``version`` makes them) and glove calibration presses (deterministic for the seed)."""
    (root / "objects").mkdir(parents=True, exist_ok=True)
    objects = {}
    for name, obj in catalog(version).items():
        path = root / "objects" / f"{name}.obj"
        if not path.exists():
            tmp = path.with_suffix(".tmp.obj")
            obj.mesh().export(tmp)
            os.replace(tmp, path)
        objects[name] = {"mesh": f"objects/{name}.obj", "mass": obj.mass, "scale": 1.0, "category": obj.category,
                         "friction": obj.friction}
    cals = {}
    for side, glove_id in GLOVES.items():
        path = root / "calibration" / f"{glove_id}.h5"
        if not path.exists():
            rng = np.random.default_rng([seed, 11, 0 if side == "right" else 1])
            taxel, force, adc = press_protocol(_glove(side, seed), L.PRESSURE, rng)
            write_calibration_records(path, CalibrationRecords(glove_id, taxel, force, adc))
        cals[glove_id] = f"calibration/{glove_id}.h5"
    return {"objects": objects, "calibrations": cals}


def assign_splits(entries: list[dict], seed: int, holdout: int | None = None) -> None:
    """A fixed, seeded eval split that covers single-hand and bimanual sequences: ~10 % of each of RH, LH
    and BiH, or ``holdout`` sequences in all, shared out over the three in proportion to their sizes."""
    rng = np.random.default_rng([seed, 99])
    for e in entries:
        e["split"] = "train"
    groups = [[i for i, e in enumerate(entries) if e["side"] == g] for g in ("RH", "LH", "BiH")]
    if holdout is None:
        counts = [max(1, int(round(EVAL_FRACTION * len(idx)))) if len(idx) >= 2 else 0 for idx in groups]
    else:
        if not 0 <= holdout < len(entries):
            raise ValueError(f"generate: holdout must be in [0, {len(entries)}) sequences, got {holdout}")
        share = [holdout * len(idx) / len(entries) for idx in groups]
        counts = [int(x) for x in share]
        for g in sorted(range(3), key=lambda g: counts[g] - share[g])[: holdout - sum(counts)]:
            counts[g] += 1  # largest remainders
    for idx, k in zip(groups, counts):
        for i in rng.permutation(idx)[:k]:
            entries[i]["split"] = "eval"


def _progress(done, wanted, t0, accepted, rejected, resumed=0):
    """A line with the attempts so far and the ETA of the ``wanted`` accepted ones at the acceptance rate
    seen so far (about half the attempts are rejected; ``resumed``: attempts made before this run)."""
    rate = (done - resumed) / max(time.perf_counter() - t0, 1e-9)
    left = max(wanted - accepted, 0) * done / max(accepted, 1)  # attempts still expected
    print(f"[generate] {done} attempts  accepted {accepted}/{wanted}  rejected {sum(rejected.values())} "
          f"{dict(rejected)}  {60 * rate:.1f} attempts/min  ETA {left / max(rate, 1e-9):.0f}s", flush=True)


def generate_synthetic(root: str | Path, num_sequences: int, seed: int = 0, workers: int | None = None,
                       max_attempts: int | None = None, quiet: bool = False, indices=None,
                       holdout: int | None = None, balance: bool = False, version: int = DATA_VERSION) -> dict:
    """Generate ``num_sequences`` accepted sequences of data ``version`` (:data:`~.objects.VERSIONS`) into
    ``root``; returns the run statistics.

    ``holdout``: how many of them form the eval split (None: ~10 % of each configuration; see
    :func:`assign_splits`). ``balance``: a third of the sequences from each configuration (RH, LH, BiH;
    without it they come in the order accepted, and bimanual tasks are rejected less often); the indices
    of a full configuration are not attempted.

    ``indices``: attempt only these indices (sequence ``<task>_<index>`` of the seed, byte for byte the
    one a full run makes) and keep those accepted, e.g. a few chosen sequences of the default data."""
    root = Path(root)
    if indices is not None:
        indices = sorted({int(i) for i in indices})
        if not indices or indices[0] < 0:
            raise ValueError(f"generate: indices must be non-negative attempt indices, got {indices}")
        num_sequences, max_attempts = len(indices), indices[-1] + 1
    catalog(version)  # refuses a version this generator cannot make, before anything is written
    root.mkdir(parents=True, exist_ok=True)
    for stale in root.rglob(".*.tmp"):  # left by a run killed mid-write; never a finished file
        stale.unlink()
    state_path = root / "generate_state.json"
    state = json.loads(state_path.read_text()) if state_path.exists() else {}
    if state and (state.get("seed") != seed or state.get("version") != version):
        raise ValueError(f"{root}: already generated with seed {state.get('seed')} (version "
                         f"{state.get('version')}), not seed {seed} version {version}; use another root or the same "
                         "seed and version")
    static = write_static_files(root, seed, version)
    outcomes: dict[int, dict] = {int(k): v for k, v in state.get("outcomes", {}).items()}
    max_attempts = max_attempts or 4 * num_sequences + 20
    workers = workers or min(os.cpu_count() or 1, 4)
    t0 = time.perf_counter()

    def accepted():
        return sorted(i for i, o in outcomes.items() if o["entry"] is not None
                      and (root / o["entry"]["file"]).exists() and (indices is None or i in indices))

    quota = _quota(num_sequences) if balance else None

    def kept():
        """The accepted indices the manifest lists: the first ``num_sequences``, or the first of each
        configuration up to its quota."""
        if quota is None:
            return accepted()[:num_sequences]
        out, count = [], dict.fromkeys(quota, 0)
        for i in accepted():
            c = configuration(i)
            if count[c] < quota[c]:
                out.append(i)
                count[c] += 1
        return out

    def short() -> dict | None:
        """With ``balance``, how many more each configuration needs (a batch attempts no more of it)."""
        if quota is None:
            return None
        have = [configuration(i) for i in kept()]
        return {c: q - have.count(c) for c, q in quota.items()}

    def save():
        from ...io import atomic_write_text

        atomic_write_text(state_path, json.dumps({"seed": seed, "version": version,
                                                  "outcomes": {str(k): v for k, v in outcomes.items()}}))

    if _finished(root, outcomes):
        save()
    resumed = len(outcomes)

    pool = process_pool(workers) if workers > 1 else None
    try:
        while len(kept()) < num_sequences:
            # the lowest indices not yet attempted (of the configurations still short): which sequences a
            # dataset holds does not depend on the batch sizes (hence the workers)
            need, open_, next_index = num_sequences - len(kept()), short(), 0
            batch = []
            while len(batch) < max(need, workers) and next_index < max_attempts:
                c = configuration(next_index)
                if (next_index not in outcomes and (indices is None or next_index in indices)
                        and (open_ is None or open_[c] > 0)):
                    batch.append(next_index)
                    if open_ is not None:
                        open_[c] -= 1
                next_index += 1
            if not batch:
                break
            futs = [pool.submit(generate_one, root, i, seed, version) for i in batch] if pool else None
            results = (f.result() for f in as_completed(futs)) if pool else (generate_one(root, i, seed, version) for i in batch)
            for out in results:
                outcomes[out.index] = {"entry": out.entry, "reason": out.reason, "seconds": out.seconds}
                save()
                if not quiet:
                    rej = {}
                    for o in outcomes.values():
                        if o["reason"]:
                            rej[o["reason"]] = rej.get(o["reason"], 0) + 1
                    _progress(len(outcomes), num_sequences, t0, len(kept()), rej, resumed)
    finally:
        if pool:
            pool.shutdown()
    keep = kept()
    entries = [dict(outcomes[i]["entry"]) for i in keep]
    assign_splits(entries, seed, holdout)
    write_manifest(root, {"name": "tactidex-synthetic", "generator": {"seed": seed, "version": version},
                          "sequences": entries, **static,
                          "subjects": {f"s{i:02d}": {"hand_scale": float(s)} for i, s in enumerate(SUBJECT_SCALES)}})
    rejected: dict[str, int] = {}
    for o in outcomes.values():
        if o["reason"]:
            rejected[o["reason"]] = rejected.get(o["reason"], 0) + 1
    attempts = len(outcomes)
    wall = time.perf_counter() - t0
    stats = {"accepted": len(entries), "attempts": attempts, "rejected": rejected,
             "rejection_rate": sum(rejected.values()) / max(attempts, 1), "wall_s": wall,
             "sequences_per_min": 60.0 * len(entries) / max(wall, 1e-9)}
    return stats

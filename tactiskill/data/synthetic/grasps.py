"""Grasp frames and a simulation-tested grasp search.

A grasp is the wrist pose relative to the object, given by the grasp type and a hand-frame point
``g = (gx, gy, gz)`` (m, scaled with the subject) that should coincide with the object's grasp centre:

* ``top``: palm down, fingers along the horizontal direction ``yaw``; the object sits under the palm
  between the thumb and the curling fingers;
* ``side``: palm facing the object horizontally (approach along ``yaw``), thumb up.

Candidates are tried in simulation (approach, close, lift 8 cm, hold); the first that lifts the
object without slip is kept, so every scripted grasp in the dataset is one physics can hold.
"""

from __future__ import annotations

import ast
import hashlib
import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ...sim import geometry as G
from ...sim.objects import cache_dir
from ...io import atomic_write_text
from .objects import DATA_VERSION, VERSIONS, CatalogObject, catalog


@dataclass(frozen=True)
class Grasp:
    kind: str
    yaw: float
    g: tuple[float, float, float]
    digits: tuple[bool, ...]

    def wrist(self, side: str, center: np.ndarray, scale: float):
        """World wrist pose (pos, quat) that puts the hand-frame point g on ``center``."""
        r = grasp_rotation(self.kind, self.yaw, side)
        g = np.array(self.g) * np.array([1.0, 1.0 if side == "right" else -1.0, 1.0]) * scale
        return center - r @ g, G.from_matrix(r)


def grasp_rotation(kind: str, yaw: float, side: str) -> np.ndarray:
    u = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    thumb = 1.0 if side == "right" else -1.0
    if kind == "top":
        x = np.array([0.0, 0.0, -1.0])  # palm normal down
        z = u  # fingers along u
    elif kind == "side":
        x = u  # palm faces along u
        y = np.array([0.0, 0.0, thumb])  # thumb up
        z = np.cross(x, y)
        return np.stack([x, y, z], 1)
    else:
        raise ValueError(f"unknown grasp kind {kind!r}")
    y = np.cross(z, x)
    return np.stack([x, y, z], 1)


def grasp_center(obj: CatalogObject) -> np.ndarray:
    """Object-frame grasp centre: mid-height for side grasps, near the top for top grasps."""
    h = obj.height
    if obj.grasp == "side":
        return np.array([0.0, 0.0, min(0.5 * h, 0.06)])
    return np.array([0.0, 0.0, max(0.5 * h, h - 0.025)])


GRASP_CACHE_VERSION = 5
NUM_SUBJECTS = 10  # synthetic subjects, each with its own hand scale
SUBJECT_SCALES = np.round(np.linspace(0.92, 1.08, NUM_SUBJECTS), 3)
GRASP_S = 1.1  # closing time before the lift


def grip_force(mass: float) -> float:
    """Nominal grip force per finger (N) for an object of ``mass`` kg (humans grip ~1.5-3x the load)."""
    return float(np.clip(2.5 + 12.0 * mass, 2.5, 7.0))
MAX_SLIP = 0.02  # m of object motion in the hand frame while lifted
ALL5 = (True,) * 5
TRIPOD = (True, True, True, False, False)


def standoff(obj: CatalogObject, kind: str, yaw: float) -> float:
    """Distance (m) from the grasp centre to the object surface facing the palm, measured on the part
    of the object the hand closes on (within 2 cm of the grasp height for side grasps)."""
    v = obj.mesh().vertices
    c = grasp_center(obj)
    if kind == "top":
        return float(v[:, 2].max() - c[2])
    near = v[np.abs(v[:, 2] - c[2]) < 0.02]
    near = near if len(near) else v
    u = np.array([np.cos(yaw), np.sin(yaw)])
    return float(np.max(np.abs(near[:, :2] @ u)))


PALM_HALF_THICKNESS = 0.013


def candidates(obj: CatalogObject):
    """Grasp candidates, the object's preferred kind first; the palm stops just off the surface."""
    small = obj.name in ("egg", "small_ball")
    digits = TRIPOD if small else ALL5
    side, top = [], []
    for yaw in (0.0, np.pi / 2):
        base = standoff(obj, "side", yaw) + PALM_HALF_THICKNESS
        side += [Grasp("side", yaw, (base + gap, 0.0, gz), ALL5)
                 for gap in (0.002, -0.004, -0.01, 0.006) for gz in (0.065, 0.055, 0.075)]
        base = standoff(obj, "top", yaw) + PALM_HALF_THICKNESS
        top += [Grasp("top", yaw, (base + gap, 0.012, gz), digits)
                for gap in (0.004, 0.012, 0.02, -0.002) for gz in (0.095, 0.085, 0.105, 0.075)]
    yield from (side + top) if obj.grasp == "side" else (top + side)


def try_grasp(obj: CatalogObject, grasp: Grasp, side: str, scale: float, f_des: float | None = None):
    """Simulate approach-close-lift-hold; returns (success, score, rel motion)."""
    from .script import Program, Segment, run
    from .sim import DemoSim

    center = grasp_center(obj)
    pos, quat = grasp.wrist(side, center, scale)
    approach = grasp_rotation(grasp.kind, grasp.yaw, side)[:, 0]
    pre = pos - 0.06 * approach + np.array([0.0, 0.0, 0.02])
    sim = DemoSim([side], [(obj, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))], scale, {side: (pre, quat)})
    lift = pos + np.array([0.0, 0.0, 0.1])
    f_des = grip_force(obj.mass) if f_des is None else f_des
    fd = np.array([2 * f_des, f_des, f_des, 0.7 * f_des, 0.5 * f_des]) * np.array(grasp.digits)
    prog = Program([
        Segment("approach", 0.5, wrist={side: (pos, quat)}, fingers={side: "open"}),
        Segment("grasp", GRASP_S, fingers={side: "close"}),
        Segment("manipulate", 0.7, wrist={side: (lift, quat)}, fingers={side: "hold"}),
        Segment("manipulate", 0.5, wobble={side: lambda t: 0.02 * np.sin(2 * np.pi * 2.5 * t) * np.array([0, 1.0, 0])},
                fingers={side: "hold"}),
    ], f_des={side: fd}, digits={side: grasp.digits})
    try:
        run(sim, prog)
    except FloatingPointError:
        return False, np.inf, np.inf
    rec = sim.rec
    z = np.array(rec.obj_pos[obj.name])[:, 2]
    n_grasp = int((0.5 + GRASP_S) * 120)
    rel = _relative_motion(rec, side, obj.name, n_grasp)
    lifted = z[-1] - z[0] > 0.06
    contacts = int(np.sum(sim.finger_force(side) > 0.2))  # digits pressing at the end of the hold
    ok = lifted and rel < MAX_SLIP and contacts >= 2
    return ok, rel + (0 if lifted else 1.0), rel


def _relative_motion(rec, side, name, start):
    wp, wq = np.array(rec.wrist_pos[side]), np.array(rec.wrist_quat[side])
    op = np.array(rec.obj_pos[name])
    local = G.rotate(G.conj(wq), op - wp)
    return float(np.max(np.linalg.norm(local[start:] - local[start], axis=1)))


@lru_cache(maxsize=8)
def _source_bytes(name: str) -> bytes:
    """A module of this package as hashed into the grasp keys: its syntax tree without imports and
    docstrings, so that moving a dependency or editing a comment changes no grasp."""
    tree = ast.parse(Path(__file__).with_name(name).read_text())
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list):
            body[:] = [b for b in body if not isinstance(b, (ast.Import, ast.ImportFrom))
                       and not (isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant) and isinstance(b.value.value, str))]
    return ast.dump(tree).encode()


def grasp_key(name: str, side: str, scale: float, version: int = DATA_VERSION) -> str:
    """The grasp's cache and table key: object (``name@variant`` for an older version's object of that
    name), side, hand scale and a hash of the mesh, the mass, the friction and the hand/sim source
    (``tests/test_data_synthetic.py`` checks that the shipped table still matches it: an edit of
    ``hand.py`` or ``sim.py`` that misses the table would make a fresh machine search every grasp again,
    and possibly find others)."""
    obj = catalog(version)[name]
    h = hashlib.sha256(np.ascontiguousarray(obj.mesh().vertices).tobytes() + repr((obj.mass, obj.friction)).encode())
    h.update(_source_bytes("hand.py") + _source_bytes("sim.py"))
    label = f"{name}@{obj.variant}" if obj.variant else name
    return f"{label}_{side}_{round(float(scale), 3):.3f}_v{GRASP_CACHE_VERSION}_{h.hexdigest()[:12]}"


@lru_cache(maxsize=256)
def find_grasp(name: str, side: str, scale: float = 1.0, version: int = DATA_VERSION) -> Grasp | None:
    """The first candidate that holds in simulation (searched once per object as data ``version`` makes it,
    side and hand scale, cached on disk under :func:`grasp_key`: the search is deterministic)."""
    scale = round(float(scale), 3)
    obj = catalog(version)[name]
    key = grasp_key(name, side, scale, version)
    table = _packaged_table()
    path = cache_dir() / "grasps" / f"{key}.json"
    d = table.get(key, "missing")
    if d in ("missing", None) and path.is_file():
        d = json.loads(path.read_text())
    if d != "missing":
        return None if d is None else Grasp(d["kind"], d["yaw"], tuple(d["g"]), tuple(d["digits"]))
    found = None
    for cand in candidates(obj):
        if try_grasp(obj, cand, side, scale)[0]:
            found = cand
            break
    atomic_write_text(path, json.dumps(None if found is None else
                                       {"kind": found.kind, "yaw": found.yaw, "g": found.g, "digits": found.digits}))
    return found


TABLE_PATH = Path(__file__).with_name("grasp_table.json")


@lru_cache(maxsize=1)
def _packaged_table() -> dict:
    """Grasps searched ahead of time for every catalogue object, side and subject scale (shipped)."""
    return json.loads(TABLE_PATH.read_text()) if TABLE_PATH.is_file() else {}


def table_jobs(scales) -> list[tuple[str, str, float, int]]:
    """The (object, side, hand scale, data version) the table holds: every single-hand object of every
    version's catalogue, an object that two versions share once."""
    jobs, keys = [], set()
    for v in sorted(VERSIONS, reverse=True):
        for n, o in catalog(v).items():
            if o.grasp == "bimanual":
                continue
            for s in ("right", "left"):
                for sc in scales:
                    k = (n, o.variant, s, float(sc))
                    if k not in keys:
                        keys.add(k)
                        jobs.append((n, s, float(sc), v))
    return jobs


def build_table(scales, workers: int = 2) -> dict:
    """Search every (object, side, scale) and return the disk-cache entries as one table."""
    from ...workers import process_pool

    jobs = table_jobs(scales)
    with process_pool(workers) as pool:
        list(pool.map(_search, jobs))
    table = {}
    for p in (cache_dir() / "grasps").glob(f"*_v{GRASP_CACHE_VERSION}_*.json"):
        table[p.stem] = json.loads(p.read_text())
    return table


def _search(job):
    find_grasp(*job)


def rekey_table(table: dict) -> dict:
    """The table under the current :func:`grasp_key` s, its grasps unchanged: after an edit of ``hand.py``
    or ``sim.py`` that leaves the search's behaviour as it was (a default made explicit, a renamed
    local), so that the grasps, hence the generated data, stay those the table was searched with."""
    variants = {o.variant: v for v in VERSIONS for o in catalog(v).values() if o.variant}
    out = {}
    for key, grasp in table.items():
        label, side, scale = key.rsplit("_", 2)[0].rsplit("_", 2)
        name, _, variant = label.partition("@")
        out[grasp_key(name, side, float(scale), variants[variant] if variant else DATA_VERSION)] = grasp
    if len(out) != len(table):
        raise ValueError(f"rekey: {len(table)} entries became {len(out)} keys")
    return out


if __name__ == "__main__":
    import sys

    if sys.argv[1:] == ["--rekey"]:
        t = rekey_table(_packaged_table())
        atomic_write_text(TABLE_PATH, json.dumps(t, indent=0, sort_keys=True))
        print(f"re-keyed {len(t)} grasps in {TABLE_PATH}")
        raise SystemExit(0)
    t = build_table(SUBJECT_SCALES)
    atomic_write_text(TABLE_PATH, json.dumps(t, indent=0, sort_keys=True))
    print(f"wrote {len(t)} grasps ({sum(v is None for v in t.values())} objects without a grasp) to {TABLE_PATH}")

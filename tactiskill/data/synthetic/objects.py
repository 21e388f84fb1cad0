"""Procedural object catalogue of the synthetic dataset (trimesh; metres, kg).

Each object is a watertight mesh whose origin is on its bottom face centre (it rests on the table at
z = 0), a mass, a category and the grasp the scripts use for it (``top``: palm down over the object;
``side``: palm facing it horizontally; ``press``: no grasp, index presses the top).

The catalogue is versioned with the data it generates (:data:`DATA_VERSION`): :func:`catalog` gives the
objects as a version made them (version 3's egg stood on its pole, an unstable equilibrium that a replay
of its recorded, noisy pose tips over; since version 4 it lies on its side, as a real egg rests).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh


@dataclass(frozen=True)
class CatalogObject:
    name: str
    category: str
    mass: float
    grasp: str
    make: callable
    friction: float = 1.0
    variant: str = ""  # an older version's object under the same name (its grasps are keyed apart: "egg@v3")

    def mesh(self) -> trimesh.Trimesh:
        m = self.make()
        m.apply_translation([0.0, 0.0, -m.bounds[0, 2]])  # bottom on z = 0
        xy = 0.5 * (m.bounds[0, :2] + m.bounds[1, :2])
        m.apply_translation([-xy[0], -xy[1], 0.0])
        return m

    @property
    def height(self) -> float:
        return float(self.mesh().bounds[1, 2])


def _revolve(profile, sections=32):
    return trimesh.creation.revolve(np.asarray(profile, dtype=float), sections=sections)


def _cup(r, h, wall=0.005, base=0.006):
    return _revolve([[0, 0], [r, 0], [r, h], [r - wall, h], [r - wall, base], [0, base]])


def _bowl(r, h):
    prof = [[0, 0], [0.6 * r, 0], [r, h], [r - 0.005, h], [0.6 * r - 0.005, 0.006], [0, 0.006]]
    return _revolve(prof)


def _bottle():
    return _revolve([[0, 0], [0.032, 0], [0.032, 0.13], [0.014, 0.16], [0.014, 0.19], [0, 0.19]])


def _lid():  # a round cap that sits on the pot
    return _revolve([[0, 0], [0.03, 0], [0.03, 0.03], [0.012, 0.034], [0, 0.034]])


def _mallet():  # a tool standing on its head: wide base, long handle
    return _revolve([[0, 0], [0.032, 0], [0.032, 0.025], [0.017, 0.03], [0.017, 0.14], [0, 0.14]])


def _stamp():  # handle with a knob on a flat stamp base
    return _revolve([[0, 0], [0.026, 0], [0.026, 0.018], [0.015, 0.022], [0.015, 0.1], [0.019, 0.105],
                     [0.019, 0.12], [0, 0.12]])


def _frustum():
    return _revolve([[0, 0], [0.032, 0], [0.022, 0.09], [0, 0.09]])


def _egg():
    """Lying on its side, its long axis horizontal, with a 3 mm flat where it rests: a faceted spheroid on
    its side rocks 11-16 degrees onto a facet from a 0.1 degree tilt; this one settles within 2 degrees."""
    m = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    m.apply_scale([0.029, 0.022, 0.022])
    v = m.vertices.copy()
    v[:, 2] = np.maximum(v[:, 2], v[:, 2].min() + 0.003)
    return trimesh.convex.convex_hull(v)


def _egg_standing():  # data version 3: on its pole
    m = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    m.apply_scale([0.022, 0.022, 0.029])
    return m


CATALOG: dict[str, CatalogObject] = {o.name: o for o in [
    CatalogObject("cube", "box", 0.12, "top", lambda: trimesh.creation.box([0.055, 0.055, 0.055])),
    CatalogObject("long_box", "box", 0.15, "side", lambda: trimesh.creation.box([0.05, 0.065, 0.12])),
    CatalogObject("can", "cylinder", 0.2, "side", lambda: trimesh.creation.cylinder(0.033, 0.12, sections=32)),
    CatalogObject("slim_cylinder", "cylinder", 0.1, "side", lambda: trimesh.creation.cylinder(0.026, 0.14, sections=24)),
    CatalogObject("ball", "sphere", 0.15, "top", lambda: trimesh.creation.icosphere(3, radius=0.036)),
    CatalogObject("small_ball", "sphere", 0.06, "top", lambda: trimesh.creation.icosphere(3, radius=0.026)),
    CatalogObject("mug", "concave", 0.18, "side", lambda: _cup(0.038, 0.095)),
    CatalogObject("bowl", "concave", 0.12, "side", lambda: _bowl(0.042, 0.05)),
    CatalogObject("plate", "thin", 0.1, "top", lambda: trimesh.creation.box([0.1, 0.06, 0.022])),
    CatalogObject("egg", "small", 0.06, "top", _egg),
    CatalogObject("mallet", "tool", 0.15, "side", _mallet),
    CatalogObject("stamp", "tool", 0.1, "side", _stamp),
    CatalogObject("bottle", "cylinder", 0.25, "side", _bottle),
    CatalogObject("pot", "multipart", 0.3, "side", lambda: _cup(0.045, 0.07, wall=0.005)),
    CatalogObject("lid", "multipart", 0.08, "top", _lid),
    CatalogObject("cone", "cylinder", 0.12, "side", _frustum),
    CatalogObject("big_box", "box", 0.4, "bimanual", lambda: trimesh.creation.box([0.12, 0.22, 0.1])),
]}

DATA_VERSION = 4  # the synthetic data's version: what the generator makes (and a default dataset's name holds)
VERSIONS = (3, 4)  # the versions it can still make
# objects as the versions before a change made them: {first version with the change: {name: the older object}}
_BEFORE = {4: {"egg": CatalogObject("egg", "small", 0.06, "top", _egg_standing, variant="v3")}}


def catalog(version: int = DATA_VERSION) -> dict[str, CatalogObject]:
    """The catalogue as data version ``version`` made it."""
    if version not in VERSIONS:
        raise ValueError(f"synthetic data version {version!r} is not one this generator makes; choose one of {VERSIONS}")
    out = dict(CATALOG)
    for since, objects in sorted(_BEFORE.items(), reverse=True):
        if version < since:
            out.update(objects)
    return out

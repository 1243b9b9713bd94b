"""Thin flat objects, 5-15 mm at their thinnest: books, phones, plates, lids, markers lying
down, scissors-like flat tools. Each is a watertight trimesh in its object frame (thinnest
axis z, so it lies flat when spawned with z up), metres, like synth.shapes."""
from __future__ import annotations

import numpy as np
import trimesh

from real2sim.errors import GeometryError
from real2sim.synth.shapes import Shape, finalise_mesh

_SEGMENTS = 32


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _book(rng):  # paperback / notebook 10-15 mm
    return trimesh.creation.box((_u(rng, .13, .24), _u(rng, .09, .17), _u(rng, .010, .015))), \
        "none"


def _phone(rng):  # phone or remote, 7-10 mm
    return trimesh.creation.box((_u(rng, .12, .17), _u(rng, .06, .08), _u(rng, .007, .010))), \
        "none"


def _plate(rng):  # flat plate or tray, 10-15 mm
    return trimesh.creation.cylinder(_u(rng, .07, .12), _u(rng, .010, .015),
                                     sections=_SEGMENTS), "axial_z"


def _lid(rng):  # jar lid / coaster, 5-10 mm
    return trimesh.creation.cylinder(_u(rng, .03, .055), _u(rng, .005, .010),
                                     sections=_SEGMENTS), "axial_z"


def _marker(rng):  # marker or pen lying down: 10-15 mm diameter, axis along x
    radius = _u(rng, .005, .0075)
    mesh = trimesh.creation.capsule(height=_u(rng, .09, .13), radius=radius,
                                    count=[16, 8])
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    return mesh, "none"


def _scissors(rng):  # two flat blades joined, 6-10 mm
    t = _u(rng, .006, .010)
    length, width = _u(rng, .12, .18), _u(rng, .012, .02)
    angle = _u(rng, .15, .45)
    parts = []
    for sign in (-1.0, 1.0):
        blade = trimesh.creation.box((length, width, t))
        blade.apply_translation([length / 2 - 0.01, 0, 0])
        blade.apply_transform(trimesh.transformations.rotation_matrix(sign * angle / 2,
                                                                      [0, 0, 1]))
        parts.append(blade)
    return trimesh.boolean.union(parts, engine="manifold"), "none"


_MAKERS = {"book": _book, "phone": _phone, "plate": _plate, "lid": _lid, "marker": _marker,
           "scissors": _scissors}


def make_thin_shape(kind: str, rng: np.random.Generator) -> Shape:
    """One random thin object of `kind` (synth.config.THIN_FAMILIES)."""
    if kind not in _MAKERS:
        raise GeometryError(f"unknown thin object {kind!r}; valid: {', '.join(_MAKERS)}")
    mesh, symmetry = _MAKERS[kind](rng)
    return Shape(kind=kind, mesh=finalise_mesh(mesh, f"thin {kind}"), symmetry=symmetry,
                 family="thin")

"""The object library: procedural shapes, thin flat objects and mesh folders, in families.

A family is a group of similar objects: "procedural" (the SHAPE_FAMILIES generators), "thin"
(synth.thin), "ycb" (a folder of YCB scans, named NNN_name), or the `category` of a folder
with an index.json (meshes_extra: box, cylinder, toy_block, ...). A non-thin object draws a
family with weight sqrt(members), then a member uniformly, so a family of 23 toy blocks is
drawn 4.8x as often as a family of one mug, not 23x: no family dominates.

Mesh names are split into train and held-out by `split_seed` (per family, a share
heldout_mesh_fraction of its members, never its last one), independent of the data seed, so
every data set made with one split_seed agrees on which objects training never saw.
"""
from __future__ import annotations

import dataclasses
import json
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import trimesh

from real2sim.errors import InputFileError
from real2sim.synth.config import THIN_FAMILIES, SynthConfig
from real2sim.synth.shapes import Shape, list_mesh_files, load_library_mesh, make_shape
from real2sim.synth.thin import make_thin_shape

SPLITS = ("train", "heldout")
_YCB_NAME = re.compile(r"^\d{3}_")


@dataclass(frozen=True)
class LibraryMesh:
    """One mesh file: name (file stem), family, path, split ("train" | "heldout"),
    extents_m (3,) of its axis-aligned bounds in its own frame."""

    name: str
    family: str
    path: str
    split: str
    extents_m: tuple[float, float, float]

    @property
    def thin(self) -> bool:
        return 0.004 <= min(self.extents_m) <= 0.016


@dataclass(frozen=True)
class ObjectLibrary:
    meshes: tuple[LibraryMesh, ...]
    procedural: tuple[str, ...]

    def split_names(self) -> dict[str, list[str]]:
        """{"train": [...], "heldout": [...]} mesh names, sorted (for dataset.json)."""
        return {s: sorted(m.name for m in self.meshes if m.split == s) for s in SPLITS}

    def families(self) -> dict[str, str]:
        return {m.name: m.family for m in sorted(self.meshes, key=lambda m: m.name)}


def build_library(cfg: SynthConfig) -> ObjectLibrary:
    """The library of cfg (cached per process: every scene of a worker reuses it)."""
    return _build_library(tuple(cfg.meshes_dirs), tuple(cfg.shape_families),
                          float(cfg.heldout_mesh_fraction), int(cfg.split_seed),
                          float(cfg.max_object_extent_m))


@lru_cache(maxsize=4)
def _build_library(dirs: tuple[str, ...], procedural: tuple[str, ...], heldout_fraction: float,
                   split_seed: int, max_extent_m: float) -> ObjectLibrary:
    found: dict[str, LibraryMesh] = {}
    for folder in dirs:
        for mesh in _scan_folder(Path(folder)):
            if max(mesh.extents_m) <= max_extent_m:
                found.setdefault(mesh.name, mesh)  # the first folder wins a name clash
    by_family: dict[str, list[LibraryMesh]] = {}
    for mesh in sorted(found.values(), key=lambda m: m.name):
        by_family.setdefault(mesh.family, []).append(mesh)
    meshes = []
    for family in sorted(by_family):
        members = by_family[family]
        rng = np.random.default_rng([split_seed, *family.encode()])
        n_held = min(len(members) - 1, int(np.floor(len(members) * heldout_fraction + 0.5)))
        held = set(rng.permutation(len(members))[:max(n_held, 0)].tolist())
        meshes += [dataclasses.replace(m, split=SPLITS[int(i in held)])
                   for i, m in enumerate(members)]
    return ObjectLibrary(tuple(meshes), procedural)


def _scan_folder(folder: Path) -> list[LibraryMesh]:
    files = list_mesh_files(folder)
    index_path = folder / "index.json"
    index = {}
    if index_path.is_file():
        try:
            index = json.loads(index_path.read_text())
        except ValueError as exc:
            raise InputFileError(f"{index_path}: cannot parse ({exc}); fix or remove it") \
                from None
    out = []
    for path in files:
        entry = index.get(path.stem)
        if entry is not None:
            family, extents = str(entry["category"]), entry["extents_m"]
        else:
            family = "ycb" if _YCB_NAME.match(path.stem) else folder.name
            extents = trimesh.load(path, force="mesh").extents.tolist()
        out.append(LibraryMesh(path.stem, family, str(path), "train",
                               tuple(float(e) for e in extents)))
    return out


def sample_object(rng: np.random.Generator, library: ObjectLibrary, split: str, thin: bool,
                  cfg: SynthConfig, max_extent_m: float = 1.0, flat_top: bool = False) -> Shape:
    """One object of the scene split: a thin one (procedural or a thin mesh, half each) when
    `thin`, else a family by sqrt(members) weight and a member uniformly. flat_top: only
    objects with a flat top when lying on their largest face (stack bases)."""
    meshes = [m for m in library.meshes if m.split == split and max(m.extents_m) <= max_extent_m
              and m.thin == thin and (not flat_top or m.family in _FLAT_FAMILIES
                                      or "box" in m.name)]
    if thin:
        if meshes and rng.random() < 0.5:
            return _load(meshes[int(rng.integers(len(meshes)))], cfg)
        kinds = ("book", "phone") if flat_top else THIN_FAMILIES
        return make_thin_shape(kinds[int(rng.integers(len(kinds)))], rng)
    families: dict[str, list] = {}
    for m in meshes:
        families.setdefault(m.family, []).append(m)
    procedural = ("box",) if flat_top else library.procedural
    if procedural:
        families["procedural"] = list(procedural)
    names = sorted(families)
    weights = np.sqrt([len(families[n]) for n in names])
    family = names[int(rng.choice(len(names), p=weights / weights.sum()))]
    member = families[family][int(rng.integers(len(families[family])))]
    if family == "procedural":
        return make_shape(member, rng)
    return _load(member, cfg)


_FLAT_FAMILIES = ("box", "toy_block")


def _load(mesh: LibraryMesh, cfg: SynthConfig) -> Shape:
    shape = load_library_mesh(mesh.path, cfg.mesh_max_faces)
    return dataclasses.replace(shape, family=mesh.family, split=mesh.split)

"""`real2sim export`: a scene folder -> an URDF, SDF or USD folder, written atomically.

OUT holds the format's files (scene.urdf + <link>.urdf + meshes/, scene.sdf + meshes/, or
scene.usda) and export.json: the format, each link's pose, mass and collider count (the
placement list for loaders that take one link at a time) and what the format kept and dropped.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from real2sim.errors import ConfigError, OutputError
from real2sim.export.scene import ExportScene, read_scene, resolve_scene_dir
from real2sim.export.sdf import SCENE_SDF, write_sdf
from real2sim.export.text import fmt
from real2sim.export.urdf import SCENE_URDF, write_urdf
from real2sim.export.usd import SCENE_USD, write_usd
from real2sim.io.atomic import atomic_output_dir, atomic_write_bytes

MANIFEST = "export.json"
MANIFEST_VERSION = 1


@dataclass(frozen=True)
class Format:
    """One target format: its entry file, its writer and what it keeps of the MJCF."""

    entry: str
    write: Callable[[ExportScene, Path], list[str]]
    kept: tuple[str, ...]
    dropped: tuple[str, ...]


_COMMON_KEPT = ("body poses", "masses, centres of mass, principal inertias and axes",
                "collision hulls (the convex hulls MuJoCo collides with) and primitives",
                "visual meshes and colours", "fixed table, static parts and floor")
_COMMON_DROPPED = ("camera and lights", "solver options (impratio, integrator, cone)",
                   "torsional and rolling friction, solref/solimp, margins",
                   "contype/conaffinity bits (colliders all collide with each other)")
FORMATS = {
    "urdf": Format(SCENE_URDF, write_urdf,
                   _COMMON_KEPT + ("sliding friction as PyBullet's <contact><lateral_friction>",),
                   _COMMON_DROPPED + ("gravity and timestep", "capsules become convex hull "
                                      "meshes", "the floor plane becomes a 0.1 m box")),
    "sdf": Format(SCENE_SDF, write_sdf,
                  _COMMON_KEPT + ("sliding friction (mu, mu2)", "gravity and timestep",
                                  "capsules and the floor plane as native shapes"),
                  _COMMON_DROPPED),
    "usd": Format(SCENE_USD, write_usd,
                  _COMMON_KEPT + ("sliding friction as physics materials "
                                  "(static = dynamic friction)", "gravity",
                                  "capsules and the floor plane as native shapes"),
                  _COMMON_DROPPED + ("timestep",)),
}


@dataclass(frozen=True)
class ExportResult:
    """Where the export went and what it holds (files relative to out_dir, sorted)."""

    out_dir: Path
    format: str
    entry: str
    files: list[str]
    links: int
    colliders: int


def default_out_dir(scene_dir: str | Path, format_name: str) -> Path:
    """<scene folder>_<format> beside the scene folder (the scene folder is left as it is)."""
    folder = Path(scene_dir)
    folder = folder.parent if folder.is_file() else folder
    folder = folder.resolve()
    return folder.parent / f"{folder.name}_{format_name}"


def export_scene(scene_dir: str | Path, format_name: str, out_dir: str | Path | None = None,
                 overwrite: bool = False) -> ExportResult:
    """Read `scene_dir` (a scene folder or its scene.xml) and write it as `format_name` into
    `out_dir` (default: default_out_dir). Raises ConfigError for an unknown format,
    InputFileError/SimulationError for a missing or broken scene, OutputError when out_dir
    exists and overwrite is False or is (or holds) the scene folder; on any failure out_dir is left as it was."""
    fmt_spec = FORMATS.get(format_name)
    if fmt_spec is None:
        raise ConfigError(f"--format {format_name!r}: unknown export format; valid: "
                          f"{', '.join(sorted(FORMATS))}")
    xml = resolve_scene_dir(scene_dir)  # a missing scene fails before anything else
    target = Path(out_dir) if out_dir is not None else default_out_dir(scene_dir, format_name)
    scene_folder, resolved = xml.parent.resolve(), target.resolve()
    if resolved == scene_folder or resolved in scene_folder.parents:
        # --overwrite would replace the scene being exported
        raise OutputError(f"--out {target} is the scene folder or holds it; choose a folder "
                          "outside the scene")
    scene = read_scene(scene_dir)
    with atomic_output_dir(target, overwrite) as tmp:
        files = fmt_spec.write(scene, tmp)
        manifest = build_manifest(scene, format_name, fmt_spec, files)
        atomic_write_bytes(tmp / MANIFEST, (json.dumps(manifest, indent=2, sort_keys=True)
                                            + "\n").encode("utf-8"))
    return ExportResult(out_dir=target, format=format_name, entry=fmt_spec.entry,
                        files=sorted(files + [MANIFEST]), links=len(scene.links),
                        colliders=sum(len(link.colliders) for link in scene.links))


def build_manifest(scene: ExportScene, format_name: str, fmt_spec: Format,
                   files: list[str]) -> dict:
    """export.json's content: no absolute path, floats in the writers' format."""
    def numbers(values) -> list[float]:
        return [float(fmt(v)) for v in values]

    links = []
    for link in scene.links:
        entry = {"name": link.name, "fixed": link.fixed, "pos": numbers(link.pos),
                 "quat_wxyz": numbers(link.quat), "mass_kg": float(fmt(link.mass)),
                 "colliders": len(link.colliders), "visuals": len(link.visuals)}
        if format_name == "urdf":
            entry["file"] = f"{link.name}.urdf"
        links.append(entry)
    return {"format": format_name, "version": MANIFEST_VERSION, "source": "scene.xml",
            "entry": fmt_spec.entry, "frame": "scene (the MJCF's world), z up, metres, kg",
            "links": links, "files": sorted(files), "kept": list(fmt_spec.kept),
            "dropped": list(fmt_spec.dropped)}

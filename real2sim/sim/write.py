"""Write a scene spec to disk (scene.xml + meshes/*.obj), deterministically, and verify it loads.

Same spec, same bytes: the OBJ text is fixed-format (spec.format_obj), the XML comes from
MjSpec.to_xml (elements in insertion order, which build_spec keeps sorted by object name),
mesh files are written in sorted order and no path is absolute.
"""
from __future__ import annotations

import copy
import dataclasses
import hashlib
import re
from collections import OrderedDict
from pathlib import Path
from typing import Callable, Sequence

import mujoco
import numpy as np

from real2sim.config import SceneConfig
from real2sim.errors import OutputError, SimulationError
from real2sim.sim.overlap import resolve_overlaps
from real2sim.sim.scene import SceneObject
from real2sim.sim.spec import build_spec
from real2sim.types import CameraIntrinsics, StaticPart, TablePlane

SCENE_FILE = "scene.xml"


# A build loads each scene it writes several times (the write's check, settle, repair, push
# test, default options, preview): 13 loads of 42 ms on a 5-object photo, more with a bin's
# hundreds of hulls. Compiled models are kept by the digest of what MuJoCo reads.
MODEL_MEMO_SIZE = 4
_MODELS: OrderedDict[str, mujoco.MjModel] = OrderedDict()
_FILE_ATTR = re.compile(rb'\bfile="([^"]+)"')
_DIR_ATTR = re.compile(rb'\b(meshdir|texturedir|assetdir)="([^"]+)"')


def load_model(xml_path: str | Path) -> mujoco.MjModel:
    """MjModel from an MJCF file on disk; MuJoCo's own message in SimulationError on failure.
    A copy of a memoised model when scene.xml and every file it names are byte for byte
    those of a recent load (each caller may change its copy's options)."""
    xml_path = Path(xml_path)
    if not xml_path.is_file():
        raise SimulationError(f"{xml_path}: scene file does not exist; build the scene first")
    key = model_key(xml_path)
    if key is not None and key in _MODELS:
        _MODELS.move_to_end(key)
        return copy.copy(_MODELS[key])
    try:
        model = mujoco.MjModel.from_xml_path(str(xml_path))
    except ValueError as exc:
        raise SimulationError(f"{xml_path}: MuJoCo could not load the scene: {exc}") from None
    if key is not None:
        _MODELS[key] = copy.copy(model)
        while len(_MODELS) > MODEL_MEMO_SIZE:
            _MODELS.popitem(last=False)
    return model


def model_key(xml_path: str | Path) -> str | None:
    """Digest of scene.xml and the bytes of every asset file it names, found in its
    meshdir, texturedir, assetdir or beside it; None (no memo) when a named file is not
    found there or the scene includes other MJCF files (their assets resolve elsewhere)."""
    try:
        xml = xml_path.read_bytes()
    except OSError:
        return None
    if b"<include" in xml:
        return None
    digest = hashlib.sha1(xml)
    folders = [xml_path.parent / value.decode() for _, value in _DIR_ATTR.findall(xml)]
    folders.append(xml_path.parent)
    for name in _FILE_ATTR.findall(xml):
        path = next((f / name.decode() for f in folders if (f / name.decode()).is_file()), None)
        if path is None:
            return None
        try:
            digest.update(name + b"\0" + path.read_bytes())
        except OSError:
            return None
    return digest.hexdigest()


def _asset_files(spec: mujoco.MjSpec) -> list[tuple[str, str]]:
    """(folder, file) of every mesh, height field and texture file of `spec`, sorted: meshes
    and height fields live in meshdir, textures in texturedir (an attached robot's files sit
    in a subfolder, `robot/...`)."""
    meshdir = spec.compiler.meshdir or "."
    texturedir = spec.compiler.texturedir or "."
    files = {(meshdir, item.file) for item in [*spec.meshes, *spec.hfields] if item.file}
    files |= {(texturedir, t.file) for t in spec.textures if t.file}
    for folder, name in sorted(files):
        if Path(folder).is_absolute():
            raise SimulationError(f"asset folder '{folder}' is absolute; use a relative folder "
                                  "like 'meshes'")
        if Path(name).is_absolute() or ".." in Path(name).parts:
            raise SimulationError(f"asset file '{name}' is absolute or leaves its folder; "
                                  "asset files must be relative names inside meshdir")
        if name not in spec.assets:
            raise SimulationError(f"asset file '{name}' has no bytes in spec.assets; build the "
                                  "spec with build_spec (it stores every mesh there)")
    return sorted(files)


def _remove_stale_meshes(out_dir: Path, meshdir: Path, written: set[Path]) -> None:
    """Delete mesh files an earlier write of this folder left (a rebuilt object may have fewer
    parts), so the folder holds exactly what scene.xml names."""
    if meshdir.resolve() == out_dir.resolve():
        return  # meshdir "." is the scene folder itself: other outputs live there
    for path in meshdir.rglob("*"):
        if path.is_file() and path not in written:
            path.unlink()


def write_scene(spec: mujoco.MjSpec, out_dir: str | Path) -> Path:
    """Write out_dir/scene.xml and out_dir/<meshdir>/*.obj from `spec`, then load it back.

    Returns the path of scene.xml. Raises SimulationError with MuJoCo's message when the
    written file does not load, OutputError when out_dir cannot be written.
    """
    out_dir = Path(out_dir)
    meshdir = spec.compiler.meshdir or "."
    if Path(meshdir).is_absolute():
        raise SimulationError(f"meshdir '{meshdir}' is absolute; use a relative folder like 'meshes'")
    files = _asset_files(spec)
    try:
        xml = spec.to_xml()
    except ValueError as exc:
        raise SimulationError(f"scene spec could not be written as MJCF: {exc}") from None
    contents = {(Path(folder) / name).as_posix(): spec.assets[name] for folder, name in files}
    contents[SCENE_FILE] = xml.encode("utf-8")
    xml_path = _write_folder(out_dir, contents, meshdir)
    load_model(xml_path)
    return xml_path


def _write_folder(out_dir: Path, files: dict[str, bytes], meshdir: str) -> Path:
    """Write files (path relative to out_dir -> bytes) and delete the mesh files an earlier
    write left beside them; returns scene.xml's path."""
    try:
        (out_dir / meshdir).mkdir(parents=True, exist_ok=True)
        for name, data in files.items():
            (out_dir / name).parent.mkdir(parents=True, exist_ok=True)
            (out_dir / name).write_bytes(data)
        _remove_stale_meshes(out_dir, out_dir / meshdir, {out_dir / name for name in files})
    except OSError as exc:
        raise OutputError(f"{out_dir}: cannot write the scene ({exc.strerror}); "
                          "check the folder's permissions and free space") from None
    return out_dir / SCENE_FILE


def place_and_write_scene(table: TablePlane, objects: list[SceneObject],
                          intrinsics: CameraIntrinsics, table_from_cam: np.ndarray,
                          cfg: SceneConfig, out_dir: str | Path,
                          scene_from_table: np.ndarray | None = None,
                          prepare: Callable[[list[SceneObject]], list[SceneObject]] | None = None,
                          statics: Sequence[StaticPart] = (),
                          as_placed: bool = False) -> tuple[Path, list[SceneObject]]:
    """resolve_overlaps + build_spec + write_scene; returns (scene.xml, the objects as placed,
    carrying their overlap_shift_table and flags). prepare: applied to the placed objects
    before the spec is built (the pipeline infers supports and adds footprint bases there).
    as_placed: `objects` come from an earlier write (settled or kept poses): write them with
    their bases, pads and supports, without overlap resolution or prepare, so the file holds
    exactly the state that was settled (bases re-derived at a settled pose differ, and the
    re-validated scene would not be the one that came to rest)."""
    if as_placed:
        placed = list(objects)
    else:
        # Bases and pads are derived from the placement: drop those of an earlier one, or
        # overlap resolution would push against stale ones.
        objects = [dataclasses.replace(o, base_part=None, pads=[]) for o in objects]
        placed = resolve_overlaps(objects, table, cfg, statics)
        if prepare is not None:
            placed = prepare(placed)
    spec = build_spec(table, placed, intrinsics, table_from_cam, cfg, scene_from_table,
                      statics=statics)
    return write_scene(spec, out_dir), placed


def read_scene_files(out_dir: str | Path, meshdir: str = "meshes") -> dict[str, bytes]:
    """The bytes of scene.xml and every file under out_dir/meshdir, by path relative to
    out_dir: what a write of the folder left, kept so that it can be put back
    (restore_scene_files) instead of building that scene again."""
    out_dir = Path(out_dir)
    paths = [out_dir / SCENE_FILE, *sorted(p for p in (out_dir / meshdir).rglob("*")
                                           if p.is_file())]
    return {p.relative_to(out_dir).as_posix(): p.read_bytes() for p in paths}


def restore_scene_files(out_dir: str | Path, files: dict[str, bytes],
                        meshdir: str = "meshes") -> Path:
    """Write `files` (from read_scene_files) back into out_dir and delete the mesh files a
    later write added; returns scene.xml's path."""
    return _write_folder(Path(out_dir), files, meshdir)

"""The one loader of the synthetic data set format (version 2, see docs/data_format.md).

Training and evaluation read data sets only through `load_dataset`. Images are read lazily
(on first access of `SynthView.color` / `depth_m` / `masks`) so a scene with many views costs
nothing until used; meshes are small and read when the scene is loaded.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

from real2sim.errors import DataError
from real2sim.types import CameraIntrinsics

FORMAT_NAME = "real2sim-synth"
FORMAT_VERSION = 2  # 2: layouts, support/touching/split per object, roll per view
SYMMETRIES = ("none", "axial_z", "spherical")
SCENE_PREFIX = "scene_"
VIEW_PREFIX = "view_"


@dataclass
class SynthObject:
    """One ground-truth object.

    mesh: trimesh.Trimesh, watertight, in the OBJECT frame, metres.
    world_from_object: (4, 4) maps object coordinates to world coordinates (table top z = 0).
    symmetry: "none" | "axial_z" (about the object z axis) | "spherical".
    color: (3,) uint8-range RGB of its base colour.
    support: "table" | "bin" | index of the object it rests on; touching: indices of the
    objects within 2 mm; split: "train" | "heldout" (its mesh); visible_fraction: per view,
    the share of the object the view sees (occlusion and image border), in [0, 1].
    """

    name: str
    kind: str
    mesh: trimesh.Trimesh
    world_from_object: np.ndarray
    symmetry: str
    color: tuple[int, int, int]
    support: str | int = "table"
    touching: tuple[int, ...] = ()
    split: str = "train"
    visible_fraction: tuple[float, ...] = ()
    family: str = ""

    def mesh_world(self) -> trimesh.Trimesh:
        """A copy of the mesh in world coordinates."""
        return self.mesh.copy().apply_transform(self.world_from_object)


@dataclass(eq=False)
class SynthView:
    """One rendered RGB-D view; images are read from disk on first access and cached.

    color: (H, W, 3) uint8 RGB.  depth_m: (H, W) float32 metres, 0 = no data.
    masks: (H, W) int32, 0 table/background, k+1 = object k of the scene.
    world_from_cam: (4, 4) maps OpenCV camera coordinates to world coordinates.
    """

    intrinsics: CameraIntrinsics
    world_from_cam: np.ndarray
    depth_scale: float
    color_path: Path
    depth_path: Path
    camera_path: Path
    masks_path: Path
    extra: dict = field(default_factory=dict)  # the other camera.json keys (sensor, ...)

    @property
    def roll_rad(self) -> float:
        """Rotation of the image about the optical axis (0 level, pi upside down)."""
        return float(self.extra.get("roll_rad", 0.0))

    @property
    def elevation_rad(self) -> float:
        """Angle of the optical axis below the table plane (pi / 2 = straight down)."""
        return float(self.extra.get("elevation_rad", 0.0))

    @cached_property
    def color(self) -> np.ndarray:
        return _read_image(self.color_path, mode="RGB").astype(np.uint8)

    @cached_property
    def depth_m(self) -> np.ndarray:
        raw = _read_image(self.depth_path, mode=None)
        if raw.dtype != np.uint16 and raw.dtype != np.int32:
            raise DataError(f"{self.depth_path}: depth must be a 16-bit PNG, got {raw.dtype}; "
                            "regenerate the data set")
        # Scaled in float64 then rounded to float32, as io.images.load_depth does: the
        # evaluator's frame must be bit-identical to what `real2sim build` reads from the file.
        return (raw.astype(np.float64) * self.depth_scale).astype(np.float32)

    @cached_property
    def masks(self) -> np.ndarray:
        return _read_image(self.masks_path, mode="L").astype(np.int32)


@dataclass
class SynthScene:
    """One scene: objects (ground truth) and views. table_size: (3,) sx, sy, thickness metres;
    the table top is the plane z = table_top_z (0.0 in version 1) of the world frame."""

    scene_id: str
    path: Path
    objects: list[SynthObject]
    table_size: np.ndarray
    table_top_z: float
    views: list[SynthView]
    extra: dict = field(default_factory=dict)  # unknown scene.json keys (compatible extensions)
    layout: str = "sparse"  # sparse | clutter | stack | bin | edge
    split: str = "train"  # "heldout" when its library meshes are all held-out ones


@dataclass
class SynthDataset:
    """A data set folder. `info` is the parsed dataset.json."""

    path: Path
    info: dict
    scene_ids: list[str]

    def __len__(self) -> int:
        return len(self.scene_ids)

    @property
    def seed(self) -> int:
        return int(self.info.get("seed", 0))

    @property
    def n_views(self) -> int:
        return int(self.info["views"])

    def load_scene(self, index: int | str) -> SynthScene:
        """Scene by position in `scene_ids` (int) or by its id ("scene_00003")."""
        if isinstance(index, str):
            if index not in self.scene_ids:
                raise DataError(f"{self.path}: no scene '{index}'; the data set has "
                                f"{len(self.scene_ids)} scenes ({self.scene_ids[:3]}...)")
            scene_id = index
        else:
            if not -len(self.scene_ids) <= int(index) < len(self.scene_ids):
                raise DataError(f"{self.path}: scene index {index} out of range; the data set "
                                f"has {len(self.scene_ids)} scenes")
            scene_id = self.scene_ids[int(index)]
        return load_scene_dir(self.path / scene_id)


def load_dataset(path: str | Path) -> SynthDataset:
    """Open a data set folder written by `generate_dataset`; checks format and version."""
    path = Path(path)
    info_path = path / "dataset.json"
    if not path.is_dir():
        raise DataError(f"{path}: data set folder does not exist; generate one with "
                        "`real2sim synth --out DIR` or pass the right folder")
    info = _read_json(info_path, what="dataset.json")
    if info.get("format") != FORMAT_NAME:
        raise DataError(f"{info_path}: format is {info.get('format')!r}, expected "
                        f"{FORMAT_NAME!r}; this folder is not a real2sim synthetic data set")
    if info.get("version") != FORMAT_VERSION:
        old = " (version 1 has no layouts, supports or held-out split)" \
            if info.get("version") == 1 else ""
        raise DataError(f"{info_path}: format version {info.get('version')!r} is not supported"
                        f"{old}; this loader reads version {FORMAT_VERSION}: regenerate the "
                        "data set with `real2sim synth` of this version")
    for key in ("scenes", "views"):
        if not isinstance(info.get(key), int):
            raise DataError(f"{info_path}: '{key}' must be an integer, got {info.get(key)!r}; "
                            "the file is damaged, regenerate the data set")
    scene_ids = sorted(p.name for p in path.iterdir()
                       if p.is_dir() and p.name.startswith(SCENE_PREFIX)
                       and p.name[len(SCENE_PREFIX):].isdigit())
    if len(scene_ids) != info["scenes"]:
        raise DataError(f"{path}: dataset.json lists {info['scenes']} scenes but "
                        f"{len(scene_ids)} scene folders exist; the generation was interrupted "
                        "or files were removed, regenerate the data set")
    return SynthDataset(path=path, info=info, scene_ids=scene_ids)


def load_scene_dir(scene_dir: str | Path) -> SynthScene:
    """Read one scene folder (scene.json, meshes/, view_XX/)."""
    scene_dir = Path(scene_dir)
    scene_path = scene_dir / "scene.json"
    data = _read_json(scene_path, what="scene.json")
    try:
        table = data["table"]
        table_size = np.asarray(table["size"], dtype=float).reshape(3)
        objects = [_parse_object(scene_dir, scene_path, i, o)
                   for i, o in enumerate(data["objects"])]
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{scene_path}: malformed scene description ({exc!r}); regenerate "
                        "the data set") from None
    view_dirs = sorted(p for p in scene_dir.iterdir()
                       if p.is_dir() and p.name.startswith(VIEW_PREFIX))
    views = [_parse_view(d) for d in view_dirs]
    extra = {k: v for k, v in data.items() if k not in ("objects", "table")}
    return SynthScene(scene_id=scene_dir.name, path=scene_dir, objects=objects,
                      table_size=table_size, table_top_z=float(table.get("top_z", 0.0)),
                      views=views, extra=extra, layout=str(data.get("layout", "sparse")),
                      split=str(data.get("split", "train")))


def _parse_object(scene_dir: Path, scene_path: Path, index: int, obj: dict) -> SynthObject:
    symmetry = obj.get("symmetry", "none")
    if symmetry not in SYMMETRIES:
        raise DataError(f"{scene_path}: object {index} has symmetry {symmetry!r}; valid: "
                        f"{', '.join(SYMMETRIES)}")
    mesh_path = scene_dir / obj["mesh"]
    if not mesh_path.is_file():
        raise DataError(f"{mesh_path}: mesh listed in {scene_path.name} is missing; "
                        "regenerate the data set")
    mesh = trimesh.load(mesh_path, force="mesh", process=False)
    world_from_object = _as_transform(obj["world_from_object"], scene_path)
    color = tuple(int(c) for c in obj.get("color", (128, 128, 128)))
    support = obj.get("support", "table")
    return SynthObject(name=str(obj["name"]), kind=str(obj["kind"]), mesh=mesh,
                       world_from_object=world_from_object, symmetry=symmetry,
                       color=color,  # type: ignore[arg-type]
                       support=support if isinstance(support, int) else str(support),
                       touching=tuple(int(t) for t in obj.get("touching", ())),
                       split=str(obj.get("split", "train")),
                       visible_fraction=tuple(float(v) for v in obj.get("visible_fraction", ())),
                       family=str(obj.get("family", "")))


def _parse_view(view_dir: Path) -> SynthView:
    camera_path = view_dir / "camera.json"
    cam = _read_json(camera_path, what="camera.json")
    try:
        intrinsics = CameraIntrinsics(float(cam["fx"]), float(cam["fy"]), float(cam["cx"]),
                                      float(cam["cy"]), int(cam["width"]), int(cam["height"]))
        depth_scale = float(cam.get("depth_scale", 0.001))
        world_from_cam = _as_transform(cam["world_from_camera"], camera_path)
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{camera_path}: missing or malformed field ({exc!r}); needs fx, fy, "
                        "cx, cy, width, height, depth_scale, world_from_camera") from None
    paths = {name: view_dir / f"{name}.png" for name in ("color", "depth", "masks")}
    for name, p in paths.items():
        if not p.is_file():
            raise DataError(f"{p}: {name} image of the view is missing; regenerate the data set")
    known = ("fx", "fy", "cx", "cy", "width", "height", "depth_scale", "world_from_camera")
    return SynthView(intrinsics=intrinsics, world_from_cam=world_from_cam,
                     depth_scale=depth_scale, color_path=paths["color"],
                     depth_path=paths["depth"], camera_path=camera_path,
                     masks_path=paths["masks"],
                     extra={k: v for k, v in cam.items() if k not in known})


def _as_transform(value, where: Path) -> np.ndarray:
    t = np.asarray(value, dtype=float)
    if t.shape != (4, 4) or not np.all(np.isfinite(t)):
        raise DataError(f"{where}: expected a finite 4x4 transform, got shape {t.shape}")
    return t


def _read_json(path: Path, what: str) -> dict:
    if not path.is_file():
        raise DataError(f"{path}: {what} is missing; this folder is not a complete real2sim "
                        "synthetic data set (regenerate it)")
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise DataError(f"{path}: cannot parse {what} ({exc}); regenerate the data set") from None
    if not isinstance(data, dict):
        raise DataError(f"{path}: {what} must hold a JSON object, got {type(data).__name__}")
    return data


def _read_image(path: Path, mode: str | None) -> np.ndarray:
    try:
        with Image.open(path) as img:
            if mode is not None and img.mode != mode:
                img = img.convert(mode)
            return np.asarray(img)
    except OSError as exc:
        raise DataError(f"{path}: cannot read image ({exc}); regenerate the data set") from None

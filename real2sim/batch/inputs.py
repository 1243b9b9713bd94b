"""What a batch builds: captures found in a folder, or listed in a manifest file.

Three inputs give the same list of `Capture`s (sorted by name):
  a folder of capture folders   INPUT/<name>/{color.png, depth.png, camera.json|intrinsics.json}
                                (optional extrinsics.json); a capture folder without its own
                                camera file uses INPUT/camera.json or the batch's --camera
  a folder of name-matched pairs INPUT/<name>_color.png + INPUT/<name>_depth.png and one camera
                                file for all (INPUT/camera.json, or <name>_camera.json per pair)
  a manifest, CSV or JSONL      rows of color, depth, camera[, extrinsics][, name]; relative
                                paths are read against the manifest's folder
Discovery never opens the images: a capture whose files are missing or corrupt fails in its
own build (recorded in batch.json), not the whole batch.
"""
from __future__ import annotations

import csv
import json
import re
from dataclasses import dataclass
from pathlib import Path

from real2sim.errors import InputFileError
from real2sim.io.camera import CAMERA_FILES_BESIDE_IMAGE

COLOR_NAMES = ("color", "colour", "rgb")
COLOR_SUFFIXES = (".png", ".jpg", ".jpeg")
DEPTH_SUFFIXES = (".png", ".npy", ".exr")
EXTRINSICS_FILES = ("extrinsics.json", "extrinsics.npy", "world_from_camera.json")
MANIFEST_SUFFIXES = (".csv", ".jsonl")
MANIFEST_COLUMNS = ("color", "depth", "camera", "extrinsics", "name")
# The batch's own files live beside the scene folders; a capture may not take their names.
RESERVED_NAMES = ("batch.json", "batch.csv")
_PAIR = re.compile(r"^(?P<name>.+)[_-](?P<kind>color|colour|rgb|depth)$", re.IGNORECASE)


@dataclass(frozen=True)
class Capture:
    """One RGB-D capture to build into OUT/<name>/. Paths are absolute (workers of a Ray
    cluster do not share the driver's working folder); `camera` is a file, a preset name
    or None (a camera.json / intrinsics.json beside the colour image, as `real2sim build`)."""

    name: str
    color: str
    depth: str
    camera: str | None = None
    extrinsics: str | None = None


def _first_file(folder: Path, names) -> Path | None:
    return next((folder / n for n in names if (folder / n).is_file()), None)


def _check_name(name: str, where: str) -> str:
    if (not name or name.startswith(".") or "/" in name or "\\" in name or "\0" in name
            or name in RESERVED_NAMES):
        raise InputFileError(f"{where}: capture name {name!r} cannot be an output folder name "
                             "(empty, hidden, with a slash, or batch.json/batch.csv); rename it")
    return name


def _capture_from_folder(folder: Path, default_camera: str | None) -> Capture | None:
    """The capture in `folder`, or None when the folder holds no colour image."""
    color = _first_file(folder, [n + s for n in COLOR_NAMES for s in COLOR_SUFFIXES])
    if color is None:
        return None
    # A missing depth file is that capture's failure (exit 3 in its record), not the batch's.
    depth = _first_file(folder, ["depth" + s for s in DEPTH_SUFFIXES]) or folder / "depth.png"
    camera = _first_file(folder, CAMERA_FILES_BESIDE_IMAGE)
    extrinsics = _first_file(folder, EXTRINSICS_FILES)
    return Capture(_check_name(folder.name, str(folder)), str(color), str(depth),
                   str(camera) if camera else default_camera,
                   str(extrinsics) if extrinsics else None)


def _pair_captures(folder: Path, default_camera: str | None) -> list[Capture]:
    """Captures of `folder`'s NAME_color.* / NAME_depth.* files."""
    colors: dict[str, Path] = {}
    depths: dict[str, Path] = {}
    for path in sorted(folder.iterdir()):
        match = _PAIR.match(path.stem)
        if not path.is_file() or not match:
            continue
        kind = match["kind"].lower()
        if kind == "depth" and path.suffix.lower() in DEPTH_SUFFIXES:
            depths.setdefault(match["name"], path)
        elif kind != "depth" and path.suffix.lower() in COLOR_SUFFIXES:
            colors.setdefault(match["name"], path)
    unpaired = sorted(set(depths) - set(colors))
    if unpaired:
        raise InputFileError(f"{folder}: depth image(s) without a colour image: "
                             f"{', '.join(str(depths[n].name) for n in unpaired)}; add "
                             f"{unpaired[0]}_color.png or move the depth file away")
    captures = []
    for name, color in colors.items():
        depth = depths.get(name, folder / f"{name}_depth.png")
        camera = _first_file(folder, [f"{name}_{n}" for n in CAMERA_FILES_BESIDE_IMAGE])
        extrinsics = _first_file(folder, [f"{name}_{n}" for n in EXTRINSICS_FILES])
        captures.append(Capture(_check_name(name, str(color)), str(color), str(depth),
                                str(camera) if camera else default_camera,
                                str(extrinsics) if extrinsics else None))
    return captures


def discover_captures(input_path: str | Path, camera: str | None = None) -> list[Capture]:
    """The captures of a folder or manifest (see the module docstring), sorted by name.

    camera: the camera file or preset of captures that have none of their own (for a
    folder: INPUT/camera.json or INPUT/intrinsics.json when not given). Raises
    InputFileError when INPUT is missing, holds no capture, or two captures share a name."""
    path = Path(input_path).expanduser().resolve()
    if path.is_file():
        if path.suffix.lower() not in MANIFEST_SUFFIXES:
            raise InputFileError(f"{input_path}: a batch input is a folder of captures or a "
                                 "manifest ending in .csv or .jsonl")
        return read_manifest(path, camera)
    if not path.is_dir():
        raise InputFileError(f"{input_path}: no such folder or manifest; check the path")
    if camera is None:
        shared = _first_file(path, CAMERA_FILES_BESIDE_IMAGE)
        camera = str(shared) if shared else None
    own = _capture_from_folder(path, camera)
    captures = [own] if own is not None else []  # INPUT itself is one capture folder
    for sub in sorted(p for p in path.iterdir() if p.is_dir() and not p.name.startswith(".")):
        found = _capture_from_folder(sub, camera)
        if found is not None:
            captures.append(found)
    captures += _pair_captures(path, camera)
    if not captures:
        raise InputFileError(
            f"{input_path}: no capture found; expected sub-folders with color.png and "
            "depth.png, NAME_color.png + NAME_depth.png pairs, or a .csv/.jsonl manifest")
    return _sorted_unique([(c, c.color) for c in captures], str(input_path))


def _sorted_unique(found: list[tuple[Capture, str]], where: str) -> list[Capture]:
    """The captures sorted by name; `found` pairs each with where it came from (its colour
    file, or a manifest line) for the error when two share a name."""
    seen: dict[str, tuple[Capture, str]] = {}
    for capture, origin in found:
        if capture.name in seen:
            raise InputFileError(
                f"{where}: two captures are named {capture.name!r} ({seen[capture.name][1]} "
                f"and {origin}); give them distinct folder names or a 'name' column")
        seen[capture.name] = (capture, origin)
    return [seen[name][0] for name in sorted(seen)]


def _resolve(value: str, folder: Path) -> str:
    return str((folder / Path(value).expanduser()).resolve())


def _camera_value(value: str, folder: Path) -> str:
    # A bare word is a preset name (realsense_d435); anything path-like is a file.
    if "/" in value or "\\" in value or Path(value).suffix:
        return _resolve(value, folder)
    return value


def default_capture_name(color: str) -> str:
    """The output folder name of a manifest row without a name: 0001_color.png -> 0001,
    scenes/kitchen/color.png -> kitchen."""
    stem = Path(color).stem
    match = _PAIR.match(stem)
    if match:
        return match["name"]
    if stem.lower() in COLOR_NAMES:
        return Path(color).parent.name
    return stem


def _capture_from_row(row: dict, folder: Path, default_camera: str | None,
                      where: str) -> Capture:
    unknown = sorted(set(row) - set(MANIFEST_COLUMNS))
    if unknown:
        raise InputFileError(f"{where}: unknown column(s) {', '.join(unknown)}; valid: "
                             f"{', '.join(MANIFEST_COLUMNS)}")
    values = {}
    for key, value in row.items():
        if value is not None and not isinstance(value, str):
            raise InputFileError(f"{where}: '{key}' must be a path string, got {value!r}")
        values[key] = (value or "").strip()
    for key in ("color", "depth"):
        if not values.get(key):
            raise InputFileError(f"{where}: the '{key}' path is missing; every row needs "
                                 "color and depth (camera and extrinsics may be empty)")
    camera = values.get("camera")
    extrinsics = values.get("extrinsics")
    name = values.get("name") or default_capture_name(values["color"])
    return Capture(_check_name(name, where), _resolve(values["color"], folder),
                   _resolve(values["depth"], folder),
                   _camera_value(camera, folder) if camera else default_camera,
                   _resolve(extrinsics, folder) if extrinsics else None)


def _manifest_rows(path: Path) -> list[tuple[int, dict]]:
    """(line number, row) of a CSV (with a header line) or JSONL (one object a line)."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{path}: cannot read the manifest ({exc}); save it as UTF-8 "
                             "text") from None
    rows: list[tuple[int, dict]] = []
    if path.suffix.lower() == ".jsonl":
        for number, line in enumerate(text.splitlines(), start=1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError as exc:
                raise InputFileError(f"{path} line {number}: not valid JSON ({exc.msg}); write "
                                     'one object a line, e.g. {"color": "a.png", ...}') from None
            if not isinstance(row, dict):
                raise InputFileError(f"{path} line {number}: expected a JSON object with color, "
                                     f"depth, camera keys, got {type(row).__name__}")
            rows.append((number, row))
        return rows
    reader = csv.DictReader(text.splitlines())
    header = [h.strip() for h in (reader.fieldnames or [])]
    if "color" not in header or "depth" not in header:
        raise InputFileError(f"{path} line 1: the header must name the columns color, depth, "
                             f"camera[, extrinsics][, name]; found {', '.join(header) or 'none'}")
    reader.fieldnames = header
    for row in reader:
        if None in row:  # DictReader puts surplus cells under the key None
            raise InputFileError(f"{path} line {reader.line_num}: more cells than the header "
                                 f"has columns ({len(header)}); quote paths that hold commas")
        if any((v or "").strip() for v in row.values()):
            rows.append((reader.line_num, row))
    return rows


def read_manifest(path: str | Path, camera: str | None = None) -> list[Capture]:
    """Captures listed in a CSV/JSONL manifest, sorted by name; errors name the file and the
    line. `camera` is used by rows whose camera is empty."""
    path = Path(path).resolve()
    rows = _manifest_rows(path)
    if not rows:
        raise InputFileError(f"{path}: the manifest lists no capture; add rows of "
                             "color, depth, camera")
    found = [(_capture_from_row(row, path.parent, camera, f"{path} line {number}"),
              f"line {number}") for number, row in rows]
    return _sorted_unique(found, str(path))

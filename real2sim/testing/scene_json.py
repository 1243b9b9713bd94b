"""Compare two scene.json files field by field (the part of a built scene the MJCF lacks:
flags, validation verdict and drift, fidelity, observed points).

Exact: strings, booleans, null, key sets, list lengths and object names (so flags, warnings,
`validation.passed` and `has_nan` must match). Numbers are compared by what their key says:

    *_deg                     |a - b| <= rot_tol (degrees)
    *_m, position, box_extents |a - b| <= pos_tol (metres)
    *_kg, *_m3                |a - b| <= mass_rtol |b|
    quaternion_wxyz           rotation between the two <= rot_tol
    latent                    |a - b| <= rtol |b| as vectors (a code's near-zero entries
                              carry no relative precision of their own)
    anything else             |a - b| <= rtol |b| + 1e-9 (counts, colours, seconds)

Only COMPARED_SECTIONS are compared: config and package versions change without the scene
changing, and the camera/table poses are already in the MJCF.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

COMPARED_SECTIONS = ("format", "version", "objects", "validation", "fidelity")
_MISSING = object()


def load_scene_json(folder: str | Path) -> dict | None:
    """folder/scene.json as a dict, or None when the folder has none."""
    path = Path(folder) / "scene.json"
    return json.loads(path.read_text()) if path.is_file() else None


def _tolerance(key: str, pos_tol: float, rot_tol: float, mass_rtol: float,
               rtol: float) -> tuple[float, float]:
    """(absolute, relative) tolerance of a number stored under `key`."""
    if key.endswith("_deg"):
        return rot_tol, 0.0
    if key.endswith("_m") or key in ("position", "box_extents"):
        return pos_tol, 0.0
    if key.endswith("_kg") or key.endswith("_m3"):
        return 0.0, mass_rtol
    return 1e-9, rtol


def _quaternion_angle_deg(a: list, b: list) -> float:
    dot = abs(sum(x * y for x, y in zip(a, b)))
    norms = math.sqrt(sum(x * x for x in a) * sum(y * y for y in b)) or 1.0
    return math.degrees(2.0 * math.acos(min(1.0, dot / norms)))


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _by_name(items: list) -> dict | None:
    """A list of {"name": ...} dicts as name -> dict, or None when it is no such list."""
    if items and all(isinstance(i, dict) and isinstance(i.get("name"), str) for i in items):
        return {i["name"]: i for i in items}
    return None


def _compare(a, b, path: str, key: str, tol: dict, out: list[str]) -> None:
    if a is _MISSING and b is _MISSING:
        return
    if a is _MISSING or b is _MISSING:
        out.append(f"{path}: only in {'B' if a is _MISSING else 'A'}")
    elif isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            _compare(a.get(k, _MISSING), b.get(k, _MISSING), f"{path}.{k}", k, tol, out)
    elif isinstance(a, list) and isinstance(b, list):
        named_a, named_b = _by_name(a), _by_name(b)
        if named_a is not None and named_b is not None:
            _compare(named_a, named_b, path, key, tol, out)
        elif len(a) != len(b):
            out.append(f"{path}: A has {len(a)} items, B {len(b)}: A {a!r} B {b!r}")
        elif key == "quaternion_wxyz" and all(map(_is_number, a + b)):
            angle = _quaternion_angle_deg(a, b)
            if angle > tol["rot_tol"]:
                out.append(f"{path}: rotated {angle:.3g} deg > rot_tol {tol['rot_tol']:g}")
        elif key == "latent" and all(map(_is_number, a + b)):
            gap = math.dist(a, b)
            size = math.hypot(*b)
            if gap > tol["rtol"] * size + 1e-9:
                out.append(f"{path}: A and B {gap:.3g} apart, over rtol {tol['rtol']:g} of "
                           f"|B| = {size:.3g}")
        else:
            for i, (x, y) in enumerate(zip(a, b)):
                _compare(x, y, f"{path}[{i}]", key, tol, out)
    elif _is_number(a) and _is_number(b):
        atol, rtol = _tolerance(key, **tol)
        if not (math.isfinite(a) and math.isfinite(b)):
            if not (a == b or (math.isnan(a) and math.isnan(b))):
                out.append(f"{path}: A {a!r} B {b!r}")
        elif abs(a - b) > atol + rtol * abs(b):
            limit = f"atol {atol:g}" if atol > 1e-9 else f"rtol {rtol:g}"
            out.append(f"{path}: A {a!r} B {b!r} (differ by {abs(a - b):.3g}, {limit})")
    elif a != b or type(a) is not type(b):
        out.append(f"{path}: A {a!r} B {b!r}")


def diff_scene_json_files(a_folder: str | Path, b_folder: str | Path, **tolerances) -> list[str]:
    """diff_scene_json of a_folder/scene.json and b_folder/scene.json; [] when neither folder
    has one, one line when only one has."""
    a, b = load_scene_json(a_folder), load_scene_json(b_folder)
    if a is None and b is None:
        return []
    if a is None or b is None:
        return [f"scene.json: only in {'B' if a is None else 'A'}"]
    return diff_scene_json(a, b, **tolerances)


def diff_scene_json(a: dict, b: dict, pos_tol: float = 0.001, rot_tol: float = 1.0,
                    mass_rtol: float = 0.01, rtol: float = 0.02) -> list[str]:
    """One line per difference of scene.json dicts A and B in COMPARED_SECTIONS (rules in the
    module docs); [] when they agree. Objects are matched by name."""
    tol = {"pos_tol": pos_tol, "rot_tol": rot_tol, "mass_rtol": mass_rtol, "rtol": rtol}
    out: list[str] = []
    for section in COMPARED_SECTIONS:
        _compare(a.get(section, _MISSING), b.get(section, _MISSING), section, section, tol, out)
    return out

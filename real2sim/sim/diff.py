"""Semantic diff of two MuJoCo scenes, compared on their compiled models.

Both scenes are compiled by MuJoCo first, so formatting, attribute order, includes, defaults
classes and re-serialisation (MjSpec.to_xml) do not matter; only what the simulator sees does.

Matching: bodies, joints, geoms, meshes, cameras and lights are matched by name. An unnamed
element is keyed by its parent body and its index among the unnamed elements of the same kind
in that body, in model order: "object_00/geom[1]" is the second unnamed geom of body object_00.
Unnamed bodies use their parent body the same way ("world/body[0]"); unnamed meshes, which
have no body, are "mesh[k]" (MuJoCo names file meshes after the file, so this is rare).

Positions are in metres (pos_tol), angles in degrees (rot_tol_deg: angle of the relative
rotation for orientations, up to the shape's own symmetry for primitive geoms: a sphere's
orientation is not compared, a cylinder's or capsule's is its axis either way round, a box
or ellipsoid may turn half about an axis; angle between vectors for axes and light
directions), masses and
inertias are compared relatively (mass_rtol), geom sizes and mesh volume / extents / bounds
relatively (geom_rtol), and set-by-hand physics parameters (friction, solref, solimp, option
values, joint damping ...) relatively with param_rtol, loose enough for the 6 significant
digits MjSpec.to_xml writes.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from real2sim.errors import ConfigError, InputFileError, SimulationError
from real2sim.io.json_format import DIFF_SIGNIFICANT, json_ready, round_float
from real2sim.sim.diff_records import ELEMENTS, extract_records
from real2sim.sim.quaternions import quat_angle_deg, shape_angle_deg

RGBA_TOL = 1.0 / 255.0  # one 8-bit colour step
_REL_FLOOR = 1e-9  # denominators below this count as zero (sizes in metres, masses in kg)

# element -> [(field, comparison, tolerance name or None)]; comparisons are documented in
# _compare_field. Tolerance names are keys of the `tolerances` dict built in diff_scenes.
FIELDS: dict[str, list[tuple[str, str, str | None]]] = {
    "option": [
        ("timestep", "rel", "param_rtol"), ("gravity", "rel", "param_rtol"),
        ("integrator", "exact", None), ("cone", "exact", None), ("solver", "exact", None),
        ("impratio", "rel", "param_rtol"), ("noslip_iterations", "exact", None),
        ("iterations", "exact", None), ("tolerance", "rel", "param_rtol"),
        ("density", "rel", "param_rtol"), ("viscosity", "rel", "param_rtol"),
        ("wind", "rel", "param_rtol"), ("disableflags", "exact", None),
        ("enableflags", "exact", None)],
    "body": [
        ("parent", "exact", None), ("pos", "abs", "pos_tol"), ("quat", "rot", "rot_tol_deg"),
        ("world_pos", "abs", "pos_tol"), ("world_quat", "rot", "rot_tol_deg"),
        ("mass", "rel", "mass_rtol"), ("com", "abs", "pos_tol"),
        ("inertia", "rel_max", "mass_rtol")],
    "joint": [
        ("body", "exact", None), ("type", "exact", None), ("pos", "abs", "pos_tol"),
        ("axis", "dir", "rot_tol_deg"), ("limited", "exact", None),
        ("range", "rel", "param_rtol"), ("stiffness", "rel", "param_rtol"),
        ("damping", "rel", "param_rtol"), ("armature", "rel", "param_rtol"),
        ("frictionloss", "rel", "param_rtol")],
    "geom": [
        ("body", "exact", None), ("type", "exact", None), ("mesh", "exact", None),
        ("size", "rel", "geom_rtol"), ("pos", "abs", "pos_tol"),
        ("quat", "shape_rot", "rot_tol_deg"), ("world_pos", "abs", "pos_tol"),
        ("world_quat", "shape_rot", "rot_tol_deg"), ("friction", "rel", "param_rtol"),
        ("solref", "rel", "param_rtol"), ("solimp", "rel", "param_rtol"),
        ("contype", "exact", None), ("conaffinity", "exact", None),
        ("condim", "exact", None), ("rgba", "abs", "rgba_tol")],
    "mesh": [
        ("vertex_count", "exact", None), ("face_count", "exact", None),
        ("volume", "rel", "geom_rtol"), ("extents", "rel", "geom_rtol"),
        ("bounds", "rel_max", "geom_rtol"), ("hash", "exact", None)],
    "camera": [
        ("body", "exact", None), ("mode", "exact", None), ("pos", "abs", "pos_tol"),
        ("quat", "rot", "rot_tol_deg"), ("world_pos", "abs", "pos_tol"),
        ("world_quat", "rot", "rot_tol_deg"), ("fovy", "rel", "param_rtol")],
    "light": [
        ("body", "exact", None), ("type", "exact", None), ("pos", "abs", "pos_tol"),
        ("dir", "dir", "rot_tol_deg"), ("world_pos", "abs", "pos_tol"),
        ("world_dir", "dir", "rot_tol_deg"), ("castshadow", "exact", None),
        ("diffuse", "abs", "rgba_tol")],
}
# unit of a delta, by tolerance: positions in metres, angles in degrees, colours unitless
_UNITS = {"pos_tol": "m", "rot_tol_deg": "deg", "rgba_tol": ""}  # all others: "rel"


@dataclass(frozen=True)
class Change:
    """One difference. kind: "added" (only in B) | "removed" (only in A) | "changed".

    element: one of ELEMENTS; name: the matching key (see module docstring); field: "" for
    added/removed. a, b: JSON-friendly values (None where absent). delta: the measured
    difference in `unit` ("m", "deg", "rel" = relative), None for categorical fields.
    tol: the tolerance delta exceeded, None for exact fields.
    """

    kind: str
    element: str
    name: str
    field: str
    a: Any
    b: Any
    delta: float | None
    tol: float | None
    unit: str = ""


@dataclass
class SceneDiff:
    """Result of diff_scenes. `changes` are sorted by element order, name, field."""

    a: str
    b: str
    tolerances: dict[str, float | bool]
    changes: list[Change] = field(default_factory=list)
    matched: dict[str, int] = field(default_factory=dict)  # element -> count found in both

    @property
    def equal(self) -> bool:
        """True when the scenes agree within every tolerance."""
        return not self.changes

    def counts(self) -> dict[str, int]:
        """Number of changes per kind ("added", "removed", "changed")."""
        out = {"added": 0, "removed": 0, "changed": 0}
        for change in self.changes:
            out[change.kind] += 1
        return out

    def to_dict(self) -> dict:
        return {"a": self.a, "b": self.b, "equal": self.equal, "counts": self.counts(),
                "tolerances": self.tolerances, "matched": self.matched,
                "changes": [asdict(c) for c in self.changes]}

    def to_json(self, indent: int | None = 2) -> str:
        """Deterministic JSON text (sorted keys, no timestamps)."""
        return json.dumps(self.to_dict(), indent=indent, sort_keys=True)


def resolve_scene_xml(path: str | Path) -> Path:
    """The MJCF file for `path`: the file itself, or scene.xml inside a scene folder."""
    path = Path(path)
    if path.is_dir():
        xml = path / "scene.xml"
        if not xml.is_file():
            found = sorted(p.name for p in path.glob("*.xml"))
            raise InputFileError(
                f"{path}: folder has no scene.xml (XML files there: {found or 'none'}); "
                "pass the MJCF file itself or a real2sim scene output folder")
        return xml
    if not path.is_file():
        raise InputFileError(f"{path}: no such file or folder; pass an MJCF file or a scene folder")
    return path


def load_scene_model(path: str | Path) -> mujoco.MjModel:
    """Compile an MJCF file (.xml) or binary model (.mjb), or a folder's scene.xml."""
    xml = resolve_scene_xml(path)
    try:
        if xml.suffix == ".mjb":
            return mujoco.MjModel.from_binary_path(str(xml))
        return mujoco.MjModel.from_xml_path(str(xml))
    except ValueError as exc:
        raise SimulationError(
            f"{xml}: MuJoCo cannot compile this scene: {exc} -- fix the file (or regenerate "
            "the scene) and diff again") from None


def diff_scenes(a: str | Path | mujoco.MjModel, b: str | Path | mujoco.MjModel,
                pos_tol: float = 0.001, rot_tol_deg: float = 1.0, mass_rtol: float = 0.01,
                geom_rtol: float = 0.01, exact_mesh: bool = False,
                param_rtol: float = 1e-4) -> SceneDiff:
    """Compare scene A with scene B (files, scene folders or compiled models).

    exact_mesh: also compare a sha256 of each compiled mesh's vertices (rounded to 0.1 um)
    and faces, so any vertex edit shows up even when volume and bounds stay within geom_rtol.
    Raises InputFileError for a missing path and SimulationError when MuJoCo rejects a file.
    """
    tolerances = {"pos_tol": pos_tol, "rot_tol_deg": rot_tol_deg, "mass_rtol": mass_rtol,
                  "geom_rtol": geom_rtol, "param_rtol": param_rtol, "rgba_tol": RGBA_TOL,
                  "exact_mesh": exact_mesh}
    for key, value in tolerances.items():
        if key != "exact_mesh" and not (isinstance(value, (int, float)) and value >= 0):
            raise ConfigError(f"diff_scenes: tolerance {key}={value!r} is invalid; "
                              "give a number >= 0")
    model_a, label_a = _as_model(a)
    model_b, label_b = _as_model(b)
    records_a = extract_records(model_a, exact_mesh)
    records_b = extract_records(model_b, exact_mesh)
    result = SceneDiff(a=label_a, b=label_b, tolerances=tolerances)
    for element in ELEMENTS:
        rec_a, rec_b = records_a[element], records_b[element]
        result.matched[element] = len(rec_a.keys() & rec_b.keys())
        for name in sorted(rec_a.keys() - rec_b.keys()):
            result.changes.append(Change("removed", element, name, "", _summary(rec_a[name]),
                                         None, None, None))
        for name in sorted(rec_b.keys() - rec_a.keys()):
            result.changes.append(Change("added", element, name, "", None,
                                         _summary(rec_b[name]), None, None))
        for name in sorted(rec_a.keys() & rec_b.keys()):
            for fname, how, tol_key in FIELDS[element]:
                if fname not in rec_a[name] and fname not in rec_b[name]:
                    continue
                tol = None if tol_key is None else float(tolerances[tol_key])
                change = _compare_field(element, name, fname, how, tol,
                                        rec_a[name].get(fname), rec_b[name].get(fname),
                                        _UNITS.get(tol_key, "rel"),
                                        rec_a[name].get("type"), rec_b[name].get("type"))
                if change is not None:
                    result.changes.append(change)
    order = {e: i for i, e in enumerate(ELEMENTS)}
    result.changes.sort(key=lambda c: (order[c.element], c.name, c.field))
    return result


def _as_model(scene: str | Path | mujoco.MjModel) -> tuple[mujoco.MjModel, str]:
    if isinstance(scene, mujoco.MjModel):
        return scene, "<MjModel>"
    return load_scene_model(scene), str(resolve_scene_xml(scene))


def _compare_field(element: str, name: str, fname: str, how: str, tol: float | None,
                   a: Any, b: Any, unit: str = "", kind_a: str | None = None,
                   kind_b: str | None = None) -> Change | None:
    """None when equal within tol. Comparisons: exact (==), abs (max |a - b|), rel (max over
    components of |a - b| / max(|a|, |b|)), rel_max (max |a - b| / max |a|, |b| over all
    components: for tensors and bounds), rot (angle of the relative rotation of two wxyz
    quaternions, deg), shape_rot (rot up to the symmetry of a geom of type kind_a ==
    kind_b: a cylinder turned about its own axis is the same cylinder; quaternions.
    shape_angle_deg), dir (angle between two vectors, deg)."""
    if how == "exact" or a is None or b is None:
        if _jsonable(a) == _jsonable(b):
            return None
        return Change("changed", element, name, fname, _jsonable(a), _jsonable(b), None, None)
    va, vb = np.atleast_1d(np.asarray(a, float)), np.atleast_1d(np.asarray(b, float))
    if va.shape != vb.shape:
        return Change("changed", element, name, fname, _jsonable(a), _jsonable(b), None, None)
    if how == "abs":
        delta = float(np.max(np.abs(va - vb), initial=0.0))
    elif how == "rel":
        scale = np.maximum(np.maximum(np.abs(va), np.abs(vb)), _REL_FLOOR)
        delta = float(np.max(np.abs(va - vb) / scale, initial=0.0))
    elif how == "rel_max":
        scale = max(float(np.max(np.abs(va), initial=0.0)), float(np.max(np.abs(vb), initial=0.0)),
                    _REL_FLOOR)
        delta = float(np.max(np.abs(va - vb), initial=0.0)) / scale
    elif how == "rot":
        delta = quat_angle_deg(va, vb)
    elif how == "shape_rot":
        delta = (shape_angle_deg(kind_a, va, vb) if kind_a == kind_b
                 else quat_angle_deg(va, vb))
    elif how == "dir":
        na, nb = np.linalg.norm(va), np.linalg.norm(vb)
        if na < _REL_FLOOR or nb < _REL_FLOOR:
            delta = 0.0 if na < _REL_FLOOR and nb < _REL_FLOOR else 180.0
        else:
            cos = float(np.dot(va, vb) / (na * nb))
            delta = float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    else:
        raise ValueError(f"unknown comparison {how!r} for {element}.{fname}")
    if not np.isfinite(delta) or delta > tol:
        return Change("changed", element, name, fname, _jsonable(a), _jsonable(b),
                      _round(delta), tol, unit)
    return None


def _summary(record: dict) -> str:
    """Short text for an added/removed element: its body and type where it has them."""
    parts = [f"{k}={record[k]}" for k in ("parent", "body", "type", "mesh") if record.get(k)]
    if "world_pos" in record:
        parts.append("at " + ", ".join(f"{x:.4g}" for x in record["world_pos"]))
    if "vertex_count" in record:
        parts.append(f"{record['vertex_count']} vertices, volume {record['volume']:.4g} m^3")
    return "; ".join(parts)


def _round(x: float) -> float:
    return round_float(x, significant=DIFF_SIGNIFICANT)  # why 9 significant: io/json_format


def _jsonable(value: Any) -> Any:
    return json_ready(value, significant=DIFF_SIGNIFICANT)

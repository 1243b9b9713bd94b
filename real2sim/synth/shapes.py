"""Procedural object library with YCB-like sizes, plus repaired meshes from a folder.

Every shape is a watertight trimesh in its OBJECT frame: origin at the centre of its
axis-aligned bounds, z the symmetry axis where it has one, metres. Vertices are rounded to
1 micrometre so the mesh written to scene folders is exactly the one simulated and rendered.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import trimesh

from real2sim.errors import GeometryError, InputFileError

MESH_SUFFIXES = (".obj", ".stl", ".ply")
# Symmetry of known YCB scans about their own z axis (cans stand along z in the scans).
KNOWN_MESH_SYMMETRY = {"005_tomato_soup_can": "axial_z", "002_master_chef_can": "axial_z",
                       "007_tuna_fish_can": "axial_z", "001_chips_can": "axial_z"}
_SEGMENTS = 32  # facets around round shapes; enough for 640x480 silhouettes


@dataclass(frozen=True, eq=False)
class Shape:
    """kind: family name or "mesh:<file stem>"; mesh: watertight, object frame, metres;
    symmetry: "none" | "axial_z" | "spherical"; family: the library family it was drawn from
    ("procedural", "thin", "ycb", an index.json category, ...); split: "train" | "heldout";
    face_rgb: (F, 3) uint8 baked colour per face of `mesh` or None."""

    kind: str
    mesh: trimesh.Trimesh
    symmetry: str
    family: str = "procedural"
    split: str = "train"
    face_rgb: np.ndarray | None = None

    @property
    def thin(self) -> bool:
        """A flat object 5-15 mm at its thinnest (books, lids, plates, markers lying)."""
        return bool(0.004 <= float(self.mesh.extents.min()) <= 0.016)


def make_shape(family: str, rng: np.random.Generator) -> Shape:
    """One random member of a procedural family (see SHAPE_FAMILIES in synth.config)."""
    makers = {"box": _make_box, "cylinder": _make_cylinder, "sphere": _make_sphere,
              "ellipsoid": _make_ellipsoid, "capsule": _make_capsule, "cone": _make_cone,
              "cup": _make_cup, "l_shape": _make_l_shape, "t_shape": _make_t_shape}
    if family not in makers:
        raise GeometryError(f"unknown shape family {family!r}; valid: {', '.join(makers)}")
    mesh, symmetry = makers[family](rng)
    return Shape(kind=family, mesh=finalise_mesh(mesh, f"procedural {family}"),
                 symmetry=symmetry)


def finalise_mesh(mesh: trimesh.Trimesh, what: str) -> trimesh.Trimesh:
    """Centre on the bounds, round to 1 um, fix winding, and check it is a closed volume."""
    mesh = trimesh.Trimesh(mesh.vertices - mesh.bounds.mean(axis=0), mesh.faces, process=True)
    mesh = trimesh.Trimesh(np.round(mesh.vertices, 6), mesh.faces, process=True)
    trimesh.repair.fix_normals(mesh)
    if not (mesh.is_watertight and mesh.is_volume and mesh.volume > 0):
        raise GeometryError(f"{what}: mesh is not a closed positive volume after construction "
                            f"(watertight={mesh.is_watertight}); report this as a bug")
    return mesh


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _make_box(rng):
    # cracker box 0.06x0.16x0.21 .. gelatin box 0.03x0.09x0.07
    return trimesh.creation.box((_u(rng, .03, .09), _u(rng, .04, .17), _u(rng, .03, .21))), "none"


def _make_cylinder(rng):
    # tuna can r 0.043 h 0.033 .. chips can r 0.038 h 0.25 (capped lower for stability)
    return trimesh.creation.cylinder(_u(rng, .02, .05), _u(rng, .03, .18),
                                     sections=_SEGMENTS), "axial_z"


def _make_sphere(rng):
    # plum / lemon / orange / apple: r 0.025 .. 0.05
    return trimesh.creation.icosphere(subdivisions=3, radius=_u(rng, .025, .05)), "spherical"


def _make_ellipsoid(rng):
    radii = np.array([_u(rng, .02, .05), _u(rng, .02, .05), _u(rng, .02, .06)])
    symmetry = "none"
    if rng.random() < 0.5:  # half are spheroids: symmetric about z
        radii[1] = radii[0]
        symmetry = "axial_z"
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    mesh.apply_scale(radii)
    return mesh, symmetry


def _make_capsule(rng):
    return trimesh.creation.capsule(height=_u(rng, .02, .12), radius=_u(rng, .015, .035),
                                    count=[_SEGMENTS, _SEGMENTS // 2]), "axial_z"


def _make_cone(rng):
    return trimesh.creation.cone(_u(rng, .025, .05), _u(rng, .05, .12),
                                 sections=_SEGMENTS), "axial_z"


def _make_cup(rng):
    # mug/cup without handle: open top, hollow; wall 3-6 mm, base 5-8 mm
    radius, height = _u(rng, .03, .05), _u(rng, .06, .12)
    wall, base = _u(rng, .003, .006), _u(rng, .005, .008)
    outer = trimesh.creation.cylinder(radius, height, sections=_SEGMENTS)
    inner = trimesh.creation.cylinder(radius - wall, height, sections=_SEGMENTS)
    inner.apply_translation([0, 0, base])  # pokes out through the top: the cup is open
    return trimesh.boolean.difference([outer, inner], engine="manifold"), "axial_z"


def _make_l_shape(rng):
    # like a toy brick / drill body: two boxes sharing a corner block
    t = _u(rng, .025, .05)  # thickness of both arms
    depth = _u(rng, .03, .07)
    a, b = _u(rng, .07, .14), _u(rng, .06, .12)
    arm1 = trimesh.creation.box((a, depth, t))
    arm1.apply_translation([a / 2, 0, t / 2])
    arm2 = trimesh.creation.box((t, depth, b))
    arm2.apply_translation([t / 2, 0, b / 2])
    return trimesh.boolean.union([arm1, arm2], engine="manifold"), "none"


def _make_t_shape(rng):
    t = _u(rng, .02, .04)
    depth = _u(rng, .03, .06)
    bar, stem = _u(rng, .08, .15), _u(rng, .05, .11)
    top = trimesh.creation.box((bar, depth, t))
    top.apply_translation([0, 0, stem + t / 2 - 0.002])  # overlap so the union is one volume
    leg = trimesh.creation.box((t, depth, stem))
    leg.apply_translation([0, 0, stem / 2])
    return trimesh.boolean.union([top, leg], engine="manifold"), "none"


def list_mesh_files(meshes_dir: str | Path) -> list[Path]:
    """Sorted OBJ/STL/PLY files of a folder; InputFileError when none."""
    folder = Path(meshes_dir)
    if not folder.is_dir():
        raise InputFileError(f"{folder}: meshes folder does not exist; pass a folder of "
                             "OBJ/STL files to --meshes or leave it out")
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in MESH_SUFFIXES)
    if not files:
        raise InputFileError(f"{folder}: no {'/'.join(MESH_SUFFIXES)} files inside; pass a "
                             "folder of meshes in metres")
    return files


@lru_cache(maxsize=256)  # the whole library stays loaded: every scene draws from it
def load_library_mesh(path: str, max_faces: int) -> Shape:
    """Read a mesh file, repair it to a watertight volume, reduce it to `max_faces`.

    Cached per process: repair takes ~1 s and every scene reuses the same library.
    """
    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as exc:  # trimesh raises many kinds for corrupt files
        raise InputFileError(f"{path}: cannot read mesh ({exc}); export it as OBJ or STL") \
            from None
    if len(mesh.faces) == 0 or mesh.extents.max() > 2.0:
        raise InputFileError(f"{path}: empty mesh or larger than 2 m ({mesh.extents.max():.3g});"
                             " meshes must be in metres")
    source = mesh
    mesh = repair_mesh(mesh, what=path)
    if len(mesh.faces) > max_faces:
        reduced = _decimate(mesh, max_faces)
        if reduced.is_watertight and reduced.is_volume:
            mesh = reduced  # else keep the full mesh: correctness beats file size
    stem = Path(path).stem
    final = finalise_mesh(mesh, path)
    return Shape(kind=f"mesh:{stem}", mesh=final, symmetry=KNOWN_MESH_SYMMETRY.get(stem, "none"),
                 face_rgb=_transfer_face_colors(source, final))


def _transfer_face_colors(source: trimesh.Trimesh, final: trimesh.Trimesh) -> np.ndarray | None:
    """(F, 3) uint8 colours of final's faces from the nearest source vertex colours, or None
    when the file has no vertex colours (or only one grey)."""
    colors = getattr(source.visual, "vertex_colors", None)
    if colors is None or len(colors) != len(source.vertices):
        return None
    rgb = np.asarray(colors)[:, :3]
    if np.ptp(rgb, axis=0).max() < 8:
        return None  # one flat colour (e.g. the grey 160 of meshes without a texture)
    from scipy.spatial import cKDTree

    centred = source.vertices - source.bounds.mean(axis=0)  # finalise_mesh centres likewise
    _, nearest = cKDTree(centred).query(final.triangles_center)
    return rgb[nearest].astype(np.uint8)


def repair_mesh(mesh: trimesh.Trimesh, what: str = "mesh",
                pitch_m: float = 0.002) -> trimesh.Trimesh:
    """Watertight version of `mesh`: as is when already closed, else a signed-distance remesh.

    Scans with small holes or non-manifold edges (YCB 005, 006, 009) are re-meshed by
    marching cubes on a signed distance whose sign open3d decides by several ray parities,
    which tolerates small holes; the result stays within ~0.3 mm and ~0.5 % volume.
    """
    mesh = mesh.copy()
    mesh.merge_vertices()
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    if mesh.is_watertight and mesh.is_winding_consistent:
        trimesh.repair.fix_normals(mesh)
        if mesh.is_volume:
            return mesh
    repaired = _remesh_signed_distance(mesh, pitch_m)
    if not (repaired.is_watertight and repaired.is_volume and repaired.volume > 0):
        raise GeometryError(f"{what}: could not repair the mesh into a closed volume; fix it "
                            "in a mesh editor (close the holes) and retry")
    return repaired


def _remesh_signed_distance(mesh: trimesh.Trimesh, pitch_m: float) -> trimesh.Trimesh:
    from real2sim.native import load_open3d, raycasting_scene
    o3d = load_open3d()
    from skimage import measure

    scene = raycasting_scene([mesh])
    # an irrational-ish offset keeps flat faces off the grid planes (sdf == 0 exactly at grid
    # points makes marching cubes emit degenerate, non-manifold triangles)
    lo = mesh.bounds[0] - 3.3819 * pitch_m
    shape = np.ceil((mesh.extents + 6 * pitch_m) / pitch_m).astype(int) + 1
    grid = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), axis=-1)
    points = (grid.reshape(-1, 3) * pitch_m + lo).astype(np.float32)  # (G^3, 3)
    sdf = scene.compute_signed_distance(o3d.core.Tensor(points), nthreads=1,
                                        nsamples=5).numpy().reshape(shape)
    sdf = np.pad(sdf[1:-1, 1:-1, 1:-1], 1, constant_values=pitch_m)  # outside at the border
    verts, faces, _, _ = measure.marching_cubes(sdf, level=0.0)
    result = trimesh.Trimesh(verts * pitch_m + lo, faces[:, ::-1], process=True)
    result.update_faces(result.nondegenerate_faces())  # zero-area MC triangles pinch edges
    result.merge_vertices()
    result.remove_unreferenced_vertices()
    # sign errors near holes leave tiny bubbles; the object is the largest piece
    pieces = result.split(only_watertight=False)
    if len(pieces) > 1:
        result = max(pieces, key=lambda piece: len(piece.faces))
    if result.volume < 0:
        result.invert()
    return result


def _decimate(mesh: trimesh.Trimesh, max_faces: int) -> trimesh.Trimesh:
    from real2sim.native import load_open3d
    o3d = load_open3d()

    o3m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(mesh.vertices),
                                    o3d.utility.Vector3iVector(mesh.faces))
    o3m = o3m.simplify_quadric_decimation(target_number_of_triangles=max_faces)
    return trimesh.Trimesh(np.asarray(o3m.vertices), np.asarray(o3m.triangles), process=True)


def sample_shape(rng: np.random.Generator, families: tuple[str, ...],
                 library_files: list[Path], mesh_fraction: float, max_faces: int) -> Shape:
    """Draw one object: from the mesh library with probability mesh_fraction, else procedural."""
    use_mesh = bool(library_files) and (not families or rng.random() < mesh_fraction)
    if use_mesh:
        path = library_files[int(rng.integers(len(library_files)))]
        return load_library_mesh(str(path), max_faces)
    return make_shape(families[int(rng.integers(len(families)))], rng)

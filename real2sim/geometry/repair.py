"""Mesh repair: clean, smooth, simplify and make watertight.

Flags of a repair are stored in `mesh.metadata["flags"]` (list of str) of the returned mesh:
  "visual_hull_fallback": no manifold could be made; the mesh is the input's convex hull.
  "voxel_remeshed": repair_mesh_file had to rebuild the surface from a voxelisation.
"""
from __future__ import annotations

from pathlib import Path

import manifold3d
import numpy as np
import trimesh
import trimesh.smoothing

from real2sim.config import MeshConfig
from real2sim.errors import GeometryError, InputFileError
from real2sim.native import load_open3d

o3d = load_open3d()  # open3d without its visualisation stack (real2sim/native.py)

VOXEL_REMESH_CELLS = 160  # voxels along the longest side when a scan must be rebuilt
SLIVER_AREA_FRACTION = 1e-3  # faces below this share of the median face area are slivers


def clean_mesh(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Copy of `mesh` with merged vertices, no duplicate faces, no faces that repeat a vertex
    index and no unused vertices.

    Zero-area faces with three distinct vertices are kept: deleting a sliver from a closed
    surface opens a crack; manifold3d collapses them without opening anything.
    """
    out = trimesh.Trimesh(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64),
                          process=True, validate=False)
    faces = out.faces
    distinct = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (
        faces[:, 0] != faces[:, 2])
    out.update_faces(distinct)
    out.update_faces(out.unique_faces())
    out.remove_unreferenced_vertices()
    return out


def trace_boundary_loops(boundary: np.ndarray) -> list[np.ndarray]:
    """Split directed boundary edges (E, 2) into simple closed loops, each (L, 2) in order.

    Where holes touch at a vertex, the walk comes back to a vertex already on its path; the
    part since that vertex is cut off as its own loop, so a fan per loop stays manifold.
    Chains that do not close (inconsistent winding) are dropped.
    """
    outgoing: dict[int, list[int]] = {}
    for i, a in enumerate(boundary[:, 0].tolist()):
        outgoing.setdefault(a, []).append(i)
    used = np.zeros(len(boundary), bool)
    loops = []
    for first in range(len(boundary)):
        if used[first]:
            continue
        path: list[int] = []  # edge indices of the open walk
        position = {int(boundary[first, 0]): 0}  # vertex -> index in path of its out-edge
        edge = first
        while edge is not None:
            used[edge] = True
            path.append(edge)
            b = int(boundary[edge, 1])
            if b in position:
                k = position[b]
                loops.append(boundary[path[k:]])
                for e in path[k + 1:]:
                    position.pop(int(boundary[e, 0]), None)
                path = path[:k]
                if not path:
                    break
            else:
                position[b] = len(path)
            edge = next((j for j in outgoing.get(b, []) if not used[j]), None)
    return loops


def fill_boundary_loops(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Close every hole of `mesh` with a fan of triangles around the hole's centroid.

    Each boundary edge a->b (directed as in its face) gets the triangle (b, a, centre), so the
    patch is wound consistently with the surface around it.
    """
    unique_rows = trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)
    if len(unique_rows) == 0:
        return mesh
    boundary = np.asarray(mesh.edges[unique_rows], np.int64)  # (E, 2) directed as in faces
    vertices = [np.asarray(mesh.vertices, float)]
    new_faces = [np.asarray(mesh.faces, np.int64)]
    next_index = len(mesh.vertices)
    for loop in trace_boundary_loops(boundary):
        if len(loop) < 3:
            continue  # a two-edge slit closes by merging, not by a fan
        vertices.append(mesh.vertices[loop[:, 0]].mean(axis=0)[None])
        new_faces.append(np.column_stack([loop[:, 1], loop[:, 0],
                                          np.full(len(loop), next_index)]))
        next_index += 1
    return trimesh.Trimesh(np.vstack(vertices), np.vstack(new_faces), process=False)


def simplify_mesh(mesh: trimesh.Trimesh, max_faces: int) -> trimesh.Trimesh:
    """Quadric-decimate `mesh` (open3d) to at most about `max_faces` triangles."""
    if max_faces <= 0 or len(mesh.faces) <= max_faces:
        return mesh
    o3 = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(mesh.vertices, float)),
                                   o3d.utility.Vector3iVector(np.asarray(mesh.faces, np.int32)))
    small = o3.simplify_quadric_decimation(target_number_of_triangles=int(max_faces))
    out = trimesh.Trimesh(np.asarray(small.vertices), np.asarray(small.triangles), process=True)
    return out if len(out.faces) >= 4 else mesh


def manifold_round_trip(mesh: trimesh.Trimesh) -> trimesh.Trimesh | None:
    """Pass `mesh` through manifold3d (merges coincident vertices, drops degenerate triangles,
    rejects non-manifold input). Returns None when manifold3d cannot make a non-empty
    oriented 2-manifold of it."""
    if len(mesh.faces) == 0:
        return None
    m64 = manifold3d.Mesh64(vert_properties=np.ascontiguousarray(mesh.vertices, np.float64),
                            tri_verts=np.ascontiguousarray(mesh.faces, np.uint64))
    m64.merge()  # fills merge vectors so near-coincident seam vertices are welded
    try:
        solid = manifold3d.Manifold(m64)
    except Exception:  # manifold3d >= 4 raises ManifoldError where 3.x set status()
        return None
    if solid.status() != manifold3d.Error.NoError or solid.is_empty():
        return None
    out_mesh = solid.to_mesh64()
    faces = np.asarray(out_mesh.tri_verts, np.int64)
    out = trimesh.Trimesh(np.asarray(out_mesh.vert_properties)[:, :3], faces, process=True)
    if out.volume < 0:  # manifold3d keeps the input's orientation; make it outward
        out = trimesh.Trimesh(out.vertices, out.faces[:, ::-1], process=False)
    return out if is_solid(out) else None


def is_solid(mesh: trimesh.Trimesh) -> bool:
    """True when `mesh` is watertight, consistently wound and encloses positive volume."""
    return (len(mesh.faces) >= 4 and mesh.is_watertight and mesh.is_winding_consistent
            and mesh.volume > 0)


def convex_hull_fallback(mesh: trimesh.Trimesh, name: str) -> trimesh.Trimesh:
    """The convex hull of `mesh` as a solid; raises GeometryError when it is flat."""
    points = np.asarray(mesh.vertices, float)
    if len(points) < 4 or np.linalg.matrix_rank(points - points.mean(0), tol=1e-9) < 3:
        raise GeometryError(
            f"{name}: its mesh is flat or has fewer than 4 vertices, so no solid can be made; "
            "check the occupancy grid or the input mesh file")
    hull = trimesh.convex.convex_hull(points)
    hull.metadata["flags"] = ["visual_hull_fallback"]
    return hull


def make_watertight(mesh: trimesh.Trimesh, cfg: MeshConfig,
                    name: str = "object") -> trimesh.Trimesh:
    """Clean, Taubin-smooth (cfg.smooth_iterations shrink+inflate pairs), simplify to
    cfg.max_faces and make `mesh` a closed 2-manifold.

    mesh: marching-cubes output (box frame, metres). Returns a new mesh that is watertight,
    consistently wound and of positive volume; if manifold3d cannot make one, the convex hull
    with metadata["flags"] = ["visual_hull_fallback"].
    """
    cleaned = clean_mesh(mesh)
    if len(cleaned.faces) < 4:
        raise GeometryError(f"{name}: mesh has {len(cleaned.faces)} valid triangles; nothing to "
                            "repair (check the occupancy grid)")
    if cfg.smooth_iterations > 0:
        # Taubin smooths the voxel staircase without shrinking, but only in whole pairs:
        # trimesh alternates shrink (odd step) and inflate (even step), and an odd count
        # ends on a shrink (-10 % volume on a 4-voxel box). One iteration = one pair.
        trimesh.smoothing.filter_taubin(cleaned, lamb=0.5, nu=0.53,
                                        iterations=2 * int(cfg.smooth_iterations))
    simple = simplify_mesh(cleaned, cfg.max_faces)
    solid = manifold_round_trip(simple)
    if solid is None and simple is not cleaned:
        solid = manifold_round_trip(cleaned)  # decimation can create non-manifold edges
    if solid is None:
        return convex_hull_fallback(cleaned, name)
    solid.metadata["flags"] = []
    return solid


def load_mesh_file(path: str | Path) -> trimesh.Trimesh:
    """Read one mesh file (OBJ, STL, PLY, ...) as a single Trimesh, units as stored."""
    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"{path}: mesh file does not exist; check the path")
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for corrupt files
        raise InputFileError(f"{path}: cannot read as a mesh ({exc}); export it as OBJ/STL/PLY")
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise InputFileError(f"{path}: holds no triangles; export a triangle mesh")
    return loaded


def voxel_remesh(mesh: trimesh.Trimesh, cells: int = VOXEL_REMESH_CELLS) -> trimesh.Trimesh | None:
    """Rebuild a closed surface from a filled voxelisation of `mesh` (holes smaller than a
    voxel are closed). The surface grows by about half a voxel: a last resort only."""
    from real2sim.geometry.marching import extract_mesh  # same-stage helper, no cycle
    from real2sim.types import OccupancyGrid

    pitch = float(mesh.extents.max()) / cells
    voxels = mesh.voxelized(pitch).fill()
    occupancy = np.asarray(voxels.matrix, np.float32)  # (Gx, Gy, Gz) 0/1
    grid = OccupancyGrid(occupancy, np.asarray(voxels.transform[:3, 3], float), pitch)
    try:
        surface = extract_mesh(grid, MeshConfig(min_volume_m3=0.0), name="remesh")
    except GeometryError:
        return None
    return manifold_round_trip(clean_mesh(surface))


def repair_mesh_file(mesh: trimesh.Trimesh | str | Path, name: str | None = None) -> trimesh.Trimesh:
    """Watertight version of an arbitrary mesh (e.g. a YCB scan with small holes), same frame.

    Tries, in order: clean + manifold3d; drop slivers + fill each hole with a fan + manifold3d; voxel remesh (flag
    "voxel_remeshed"); convex hull (flag "visual_hull_fallback"). Nothing is simplified or
    smoothed, so a mesh that is already watertight comes back with the same volume.
    """
    if not isinstance(mesh, trimesh.Trimesh):
        name = name or str(mesh)
        mesh = load_mesh_file(mesh)
    name = name or "mesh"
    cleaned = clean_mesh(mesh)
    if len(cleaned.faces) < 4:
        raise GeometryError(f"{name}: fewer than 4 valid triangles; not a solid object")
    # Scans often hold folded slivers (T-junction fins) next to their holes: drop them first.
    area = cleaned.area_faces
    unslivered = cleaned.copy()
    unslivered.update_faces(area > SLIVER_AREA_FRACTION * np.median(area))
    unslivered.remove_unreferenced_vertices()
    filled = fill_boundary_loops(unslivered)
    solid = manifold_round_trip(cleaned)
    if solid is None:
        solid = manifold_round_trip(filled)
    if solid is not None:
        solid.metadata["flags"] = []
        return solid
    solid = voxel_remesh(cleaned)
    if solid is not None:
        solid.metadata["flags"] = ["voxel_remeshed"]
        return solid
    return convex_hull_fallback(cleaned, name)

"""Ground truth that needs geometry after the drop: which objects touch (gap under 2 mm)
and how much of each object a view sees."""
from __future__ import annotations

import numpy as np
import trimesh

from real2sim.native import load_open3d, raycasting_scene

o3d = load_open3d()  # open3d without its visualisation stack (real2sim/native.py)

TOUCH_GAP_M = 0.002  # objects closer than this touch
_SURFACE_SAMPLES = 1500


def sample_surface_fixed(mesh: trimesh.Trimesh, n: int, seed: int = 0) -> np.ndarray:
    """(n, 3) area-weighted surface points with a fixed seed (reproducible bytes), plus the
    vertices, so small faces and corners are always covered."""
    rng = np.random.default_rng(seed)
    areas = mesh.area_faces
    faces = rng.choice(len(areas), size=n, p=areas / areas.sum())
    a, b = rng.random((2, n, 1))
    flip = (a + b) > 1
    a, b = np.where(flip, 1 - a, a), np.where(flip, 1 - b, b)
    tri = mesh.triangles[faces]  # (n, 3, 3)
    points = tri[:, 0] + a * (tri[:, 1] - tri[:, 0]) + b * (tri[:, 2] - tri[:, 0])
    return np.concatenate([points, mesh.vertices])


def touching_pairs(meshes_table: list[trimesh.Trimesh],
                   gap_m: float = TOUCH_GAP_M) -> list[list[int]]:
    """Per object, the sorted indices of the objects within gap_m of it (symmetric).
    Distances are from surface samples of each mesh to the other's exact surface, both ways."""
    n = len(meshes_table)
    touching: list[set[int]] = [set() for _ in range(n)]
    bounds = [m.bounds for m in meshes_table]
    samples = [sample_surface_fixed(m, _SURFACE_SAMPLES).astype(np.float32)
               for m in meshes_table]
    scenes = {}
    for i in range(n):
        for j in range(i + 1, n):
            if np.any(bounds[i][0] - gap_m > bounds[j][1]) or \
                    np.any(bounds[j][0] - gap_m > bounds[i][1]):
                continue
            if _min_distance(samples[i], j, meshes_table, scenes) < gap_m or \
                    _min_distance(samples[j], i, meshes_table, scenes) < gap_m:
                touching[i].add(j)
                touching[j].add(i)
    return [sorted(t) for t in touching]


def _min_distance(points: np.ndarray, target: int, meshes: list[trimesh.Trimesh],
                  scenes: dict) -> float:
    if target not in scenes:
        scenes[target] = raycasting_scene([meshes[target]], nthreads=1)
    distance = scenes[target].compute_distance(o3d.core.Tensor(points), nthreads=1).numpy()
    return float(distance.min())


def visible_fractions(masks: np.ndarray, amodal_counts: np.ndarray, stride: int) -> list[float]:
    """Per object: visible lattice pixels (masks sampled every `stride`, same lattice as
    SceneRaycaster.amodal_counts) over the lattice rays through the object; 0 when unseen."""
    n = len(amodal_counts)
    visible = np.bincount(masks[::stride, ::stride].ravel(), minlength=n + 1)[1:n + 1]
    return [round(float(min(1.0, v / a)), 4) if a else 0.0
            for v, a in zip(visible, amodal_counts)]

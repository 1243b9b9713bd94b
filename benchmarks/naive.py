"""The naive pipeline a user would write, timed against ours in benchmarks/run.py.

Per segmented object (the same PerceptionResult our build used, so the same observed
points): open3d normals oriented towards the camera, Poisson reconstruction (depth 8, the
open3d tutorial's recipe, cropped to the points' bounding box), then CoACD with its DEFAULT
parameters (`coacd.run_coacd(mesh)`), one object after the other in one process, then an
MJCF written with MjSpec (a table box, one free body per object, one mesh geom per hull).
No completion, no cache, no validation, no render.

CoACD with defaults can run for minutes on a Poisson mesh, so each object runs in a spawned
worker process with a time limit; an object past it is reported as timed out (its time is
then a lower bound). Times are measured inside the worker, so the spawn does not count.
"""
from __future__ import annotations

import multiprocessing
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from real2sim.native import load_coacd

POISSON_DEPTH = 8  # open3d's Poisson octree depth; the tutorial uses 8-9
NORMAL_RADIUS_M = 0.01  # neighbourhood for normal estimation (2.5 voxels of 4 mm)
NORMAL_MAX_NN = 30  # open3d tutorial value
CROP_MARGIN_M = 0.002  # the Poisson surface is cut to the points' box grown by this


@dataclass
class NaiveObject:
    """One object of the naive pipeline, everything in the build's table frame.

    mesh: Poisson mesh (trimesh.Trimesh, usually not watertight after the crop) or None.
    parts: CoACD's convex hulls (trimesh.Trimesh); empty when timed out or failed.
    meshing_s / decomposition_s: seconds of normals + Poisson, and of CoACD (in the worker);
    decomposition_cpu_s: CPU seconds of CoACD (all its threads); nan when timed out.
    """

    mesh: trimesh.Trimesh | None
    parts: list
    meshing_s: float
    decomposition_s: float
    decomposition_cpu_s: float = float("nan")
    timed_out: bool = False
    error: str = ""


@dataclass
class NaiveResult:
    """objects in perception order; timings_s has meshing, decomposition, decomposition_cpu
    (CPU seconds of the finished objects), mjcf (seconds)."""

    objects: list[NaiveObject]
    timings_s: dict[str, float]
    xml_path: Path | None = None
    notes: list[str] = field(default_factory=list)


def reconstruct_poisson(points_table: np.ndarray, camera_table: np.ndarray,
                        depth: int = POISSON_DEPTH) -> trimesh.Trimesh:
    """Poisson surface of observed points (N, 3) metres, normals oriented towards the camera
    centre camera_table (3,); cropped to the points' axis-aligned box (open3d tutorial)."""
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points_table, float)))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=NORMAL_RADIUS_M,
                                                                max_nn=NORMAL_MAX_NN))
    cloud.orient_normals_towards_camera_location(np.asarray(camera_table, float))
    mesh, _ = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(cloud, depth=depth)
    low = np.asarray(points_table).min(axis=0) - CROP_MARGIN_M
    high = np.asarray(points_table).max(axis=0) + CROP_MARGIN_M
    mesh = mesh.crop(o3d.geometry.AxisAlignedBoundingBox(low, high))
    return trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.triangles), process=True)


def decompose_coacd_default(mesh: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    """CoACD with every parameter at its default; parts as trimesh hulls."""
    coacd = load_coacd()
    raw = coacd.run_coacd(coacd.Mesh(np.asarray(mesh.vertices, float),
                                     np.asarray(mesh.faces, np.int32)))
    return [trimesh.Trimesh(np.asarray(v), np.asarray(f), process=False) for v, f in raw]


def mesh_naive_object(points_table: np.ndarray, camera_table: np.ndarray) -> dict:
    """Poisson step of one object: {"mesh": (vertices, faces) or None, "meshing_s"}."""
    start = time.perf_counter()
    mesh = reconstruct_poisson(points_table, camera_table)
    mesh_arrays = (np.asarray(mesh.vertices), np.asarray(mesh.faces)) if len(mesh.faces) else None
    return {"mesh": mesh_arrays, "meshing_s": time.perf_counter() - start}


def decompose_naive_object(mesh_arrays) -> dict:
    """CoACD step of one object: {"parts", "decomposition_s", "decomposition_cpu_s", "error"}."""
    if mesh_arrays is None:
        return {"parts": [], "decomposition_s": 0.0, "decomposition_cpu_s": 0.0,
                "error": "Poisson gave no faces inside the points' box"}
    start, cpu = time.perf_counter(), time.process_time()  # process_time: all threads
    try:
        parts = decompose_coacd_default(trimesh.Trimesh(*mesh_arrays, process=False))
        error = ""
    except Exception as exc:  # CoACD's C++ failures surface as many types
        parts, error = [], f"CoACD failed: {type(exc).__name__}: {exc}"
    return {"parts": [(np.asarray(p.vertices), np.asarray(p.faces)) for p in parts],
            "decomposition_s": time.perf_counter() - start,
            "decomposition_cpu_s": time.process_time() - cpu, "error": error}


def _serve_jobs(conn) -> None:
    """Worker loop: (points, camera) in; the Poisson result out, then the CoACD result (two
    messages, so a timed-out CoACD still leaves its mesh and meshing time); None ends it."""
    while True:
        job = conn.recv()
        if job is None:
            return
        meshed = mesh_naive_object(*job)
        conn.send(meshed)
        conn.send(decompose_naive_object(meshed["mesh"]))


class NaiveWorker:
    """One spawned process that runs objects one at a time; killed and replaced on timeout."""

    def __init__(self):
        self._context = multiprocessing.get_context("spawn")
        self._process = None
        self._conn = None

    def _start(self) -> None:
        parent, child = self._context.Pipe()
        self._process = self._context.Process(target=_serve_jobs, args=(child,), daemon=True)
        self._process.start()
        self._conn = parent

    def run(self, points_table: np.ndarray, camera_table: np.ndarray,
            timeout_s: float) -> tuple[dict | None, dict | None]:
        """(Poisson result, CoACD result) of one object from the worker; either is None when
        the object's time (both steps together) ran past timeout_s."""
        if self._process is None:
            self._start()
        self._conn.send((np.asarray(points_table, float), np.asarray(camera_table, float)))
        deadline = time.perf_counter() + timeout_s
        replies = []
        for _ in range(2):
            if not self._conn.poll(max(0.0, deadline - time.perf_counter())):
                break
            try:
                replies.append(self._conn.recv())
            except EOFError:  # the worker died (CoACD can abort the process)
                break
        if len(replies) < 2:
            self.close(kill=True)
        return tuple(replies + [None] * (2 - len(replies)))

    def close(self, kill: bool = False) -> None:
        if self._process is None:
            return
        if kill:
            self._process.kill()
        else:
            self._conn.send(None)
        self._process.join(timeout=10)
        self._process, self._conn = None, None


def run_naive_geometry(perception, timeout_s: float) -> list[NaiveObject]:
    """NaiveObject per perceived object, sequentially (as a user's loop would run)."""
    camera_table = np.asarray(perception.table.table_from_cam, float)[:3, 3]
    worker = NaiveWorker()
    objects = []
    try:
        for obj in perception.objects:
            meshed, decomposed = worker.run(obj.points_table, camera_table, timeout_s)
            mesh = (trimesh.Trimesh(*meshed["mesh"], process=False)
                    if meshed and meshed["mesh"] else None)
            meshing_s = meshed["meshing_s"] if meshed else float("nan")
            if decomposed is None:
                objects.append(NaiveObject(mesh, [], meshing_s, timeout_s - np.nan_to_num(
                    meshing_s), timed_out=True, error=f"over {timeout_s:.0f} s"))
                continue
            parts = [trimesh.Trimesh(v, f, process=False) for v, f in decomposed["parts"]]
            objects.append(NaiveObject(mesh, parts, meshing_s, decomposed["decomposition_s"],
                                       decomposed["decomposition_cpu_s"],
                                       error=decomposed["error"]))
    finally:
        worker.close()
    return objects


def write_naive_mjcf(objects: list[NaiveObject], out_dir: Path) -> Path:
    """scene.xml + one OBJ per hull: a 1 x 0.8 x 0.04 m table box under z = 0 and one free
    body per object at the origin with its hulls as mesh geoms (table-frame vertices)."""
    import mujoco

    out_dir.mkdir(parents=True, exist_ok=True)
    spec = mujoco.MjSpec()
    spec.compiler.meshdir = str(out_dir.resolve())  # MuJoCo resolves files from the cwd
    spec.worldbody.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX,
                            size=[0.5, 0.4, 0.02], pos=[0, 0, -0.02])
    for k, obj in enumerate(objects):
        if not obj.parts:
            continue
        body = spec.worldbody.add_body(name=f"object_{k:02d}")
        body.add_freejoint()
        for j, part in enumerate(obj.parts):
            name = f"object_{k:02d}_hull_{j:03d}"
            part.export(out_dir / f"{name}.obj")
            spec.add_mesh(name=name, file=f"{name}.obj")
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, density=500.0)
    spec.compile()  # a user checks that MuJoCo loads it (raises ValueError when not)
    xml_path = out_dir / "scene.xml"
    xml_path.write_text(spec.to_xml())
    return xml_path


def run_naive_pipeline(perception, out_dir: Path, timeout_s: float = 300.0) -> NaiveResult:
    """Naive meshing + decomposition + MJCF on a PerceptionResult, with per-stage seconds."""
    objects = run_naive_geometry(perception, timeout_s)
    notes = [f"object {k}: {o.error}" for k, o in enumerate(objects) if o.error]
    start = time.perf_counter()
    try:
        xml_path = write_naive_mjcf(objects, out_dir)
    except ValueError as exc:  # MuJoCo's compile error, e.g. a degenerate hull
        xml_path = None
        notes.append(f"MuJoCo rejected the naive scene: {exc}")
    mjcf_s = time.perf_counter() - start
    timings = {"meshing": float(np.nansum([o.meshing_s for o in objects])),
               "decomposition": float(sum(o.decomposition_s for o in objects)),
               "decomposition_cpu": float(np.nansum([o.decomposition_cpu_s for o in objects])),
               "mjcf": mjcf_s}
    return NaiveResult(objects, timings, xml_path, notes)

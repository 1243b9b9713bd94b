"""The native libraries' environment and import-order facts, owned in one place.

Two facts hold for every process that uses real2sim:
- MuJoCo picks its OpenGL backend once, when `import mujoco` runs, from MUJOCO_GL. A headless
  Linux machine (no DISPLAY, no WAYLAND_DISPLAY) needs OSMesa, the only backend that works there
  without a GPU, so `select_headless_gl` defaults MUJOCO_GL to osmesa unless the user chose one.
  It runs when this module is imported, and `real2sim/__init__.py` imports it, so any
  `import real2sim...` sets it before the sim stage imports mujoco.
- Loading coacd before open3d in one process breaks open3d (their bundled native runtimes
  clash). coacd is therefore only ever imported through `load_coacd`, which loads open3d first
  (a decomposition pool worker, which never loads open3d, asks for coacd alone).
- `import open3d` also imports open3d.visualization, whose plotly/dash/werkzeug stack is about
  0.2 s of every process's start-up; nothing here draws. Modules get open3d from `load_open3d`,
  which loads core, geometry, t, io and pipelines only.
- OpenBLAS sums a float32 matrix product in a different order with 2 threads than with 1
  (a (10240, 32) x (32, 64) product differs by 8e-6), so the completion net's grids, and with
  them the scene files, depended on OMP_NUM_THREADS: with it at 1 (as Ray sets it for a task
  of one CPU) the bundled example's scene failed its golden test (a capsule turned 14 degrees,
  a base prism 65 degrees).
  `fixed_blas_threads` runs the net with numpy's bundled OpenBLAS on 2 threads whatever the
  environment says (1 thread made the net 0.15 s slower on the 2-core machine). Machines
  whose CPUs pick other OpenBLAS kernels can still differ in the last bits.
"""
from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import sys
from pathlib import Path
from types import ModuleType
from typing import Iterator


def select_headless_gl() -> None:
    """Default MUJOCO_GL to osmesa on Linux without a display; must run before `import mujoco`."""
    if sys.platform.startswith("linux") and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        os.environ.setdefault("MUJOCO_GL", "osmesa")


def load_open3d() -> ModuleType:
    """The open3d module without open3d.visualization (see the module docstring).

    open3d's __init__ ends with `import open3d.visualization`; a placeholder in sys.modules for
    the length of that import makes it a no-op, and removing the placeholder afterwards lets a
    later `import open3d.visualization` load the real package. An open3d imported before this
    call (by user code) is returned as it is."""
    if "open3d" in sys.modules:
        return sys.modules["open3d"]
    placeholder = ModuleType("open3d.visualization")
    sys.modules["open3d.visualization"] = placeholder
    try:
        import open3d
    finally:
        if sys.modules.get("open3d.visualization") is placeholder:
            del sys.modules["open3d.visualization"]
    return open3d


def raycasting_scene(meshes, nthreads: int = 0):
    """open3d RaycastingScene of the triangles of `meshes` (trimesh-like: .vertices, .faces),
    float32 coordinates (~0.1 um at 1 m); the one place our ray casts and occupancy tests
    build their scene. nthreads 0: open3d's choice (1 in synth's worker processes)."""
    import numpy as np
    o3d = load_open3d()
    scene = o3d.t.geometry.RaycastingScene(nthreads=nthreads)
    for mesh in meshes:
        scene.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
                            o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)))
    return scene


def load_coacd(with_open3d: bool = True) -> ModuleType:
    """The coacd module, with open3d loaded before it (see the module docstring).

    with_open3d=False only in a process that never loads open3d (a decomposition pool
    worker): the clash needs both libraries, and open3d would add ~0.4 s to its start."""
    if with_open3d:
        load_open3d()  # order matters: open3d first
    import coacd

    coacd.set_log_level("error")
    return coacd


def load_mujoco_without_gl() -> ModuleType:
    """mujoco with its OpenGL backend left unloaded, for a process that never renders with GL
    (a build: its views are ray-cast, sim/raycast.py).

    `import mujoco` imports the backend MUJOCO_GL names; for osmesa that is PyOpenGL, 0.2-0.3 s
    of every build's start-up. MUJOCO_GL=disable for the length of the import skips it, and the
    variable is restored after, so child processes and a later renderer see the user's choice
    (sim/render.py loads that backend when a renderer is first made). A mujoco imported
    before this call is returned as it is."""
    if "mujoco" in sys.modules:
        return sys.modules["mujoco"]
    chosen = os.environ.get("MUJOCO_GL")
    os.environ["MUJOCO_GL"] = "disable"
    try:
        import mujoco
    finally:
        if chosen is None:
            del os.environ["MUJOCO_GL"]
        else:
            os.environ["MUJOCO_GL"] = chosen
    return mujoco


select_headless_gl()


@functools.cache
def _numpy_openblas():
    """(set, get) thread-count functions of the OpenBLAS bundled with numpy's wheel, or None
    (another BLAS: nothing to pin); looked up once per process."""
    import numpy

    for path in sorted((Path(numpy.__file__).parent.parent / "numpy.libs").glob(
            "libscipy_openblas*.so*")):
        lib = ctypes.CDLL(str(path))
        for suffix in ("64_", ""):
            setter = getattr(lib, f"scipy_openblas_set_num_threads{suffix}", None)
            getter = getattr(lib, f"scipy_openblas_get_num_threads{suffix}", None)
            if setter is not None and getter is not None:
                return setter, getter
    return None


@contextlib.contextmanager
def fixed_blas_threads(count: int = 2) -> Iterator[None]:
    """Run the block with numpy's OpenBLAS on `count` threads (module docstring), restored
    after."""
    found = _numpy_openblas()
    if found is None:
        yield
        return
    setter, getter = found
    before = int(getter())
    setter(count)
    try:
        yield
    finally:
        setter(before)


"""native.py: open3d without its visualisation stack, and the one place open3d and coacd are
imported (see its module docstring)."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_load_open3d_gives_geometry_without_the_visualisation_stack():
    probe = (
        "import sys\n"
        "from real2sim.native import load_open3d\n"
        "o3d = load_open3d()\n"
        "cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector([[0.0, 0, 0], [1, 0, 0]]))\n"
        "scene = o3d.t.geometry.RaycastingScene()\n"
        "print(len(cloud.points), sorted(m for m in ('dash', 'plotly', 'open3d.visualization')"
        " if m in sys.modules))\n"
        "import open3d.visualization\n"  # still importable on demand, the real package
        "print(callable(open3d.visualization.draw_geometries), 'dash' in sys.modules)\n")
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                            timeout=120, cwd=REPO)
    assert result.stdout.split("\n")[:2] == ["2 []", "True True"], result.stdout + result.stderr


def test_mujoco_without_gl_skips_pyopengl_and_still_renders_on_demand():
    # A build imports mujoco so (its views are ray-cast); MUJOCO_GL comes back for child
    # processes, and a GL renderer made later loads the backend it names.
    probe = (
        "import os, sys\n"
        "os.environ['MUJOCO_GL'] = 'osmesa'\n"
        "from real2sim.native import load_mujoco_without_gl\n"
        "mujoco = load_mujoco_without_gl()\n"
        "print('OpenGL' in sys.modules, os.environ['MUJOCO_GL'])\n"
        "model = mujoco.MjModel.from_xml_string('<mujoco><worldbody><camera name=\"c\" "
        "pos=\"0 0 1\"/><geom type=\"box\" size=\".1 .1 .1\"/></worldbody></mujoco>')\n"
        "data = mujoco.MjData(model)\n"
        "mujoco.mj_forward(model, data)\n"
        "from real2sim.sim.render import render_camera\n"
        "try:\n"
        "    _, depth = render_camera(model, data, 'c', 32, 24, color=False)\n"
        "    print('OpenGL' in sys.modules, round(float(depth[12, 16]), 3))\n"
        "except Exception as exc:\n"
        "    print('no GL', exc)\n")
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                            timeout=120, cwd=REPO)
    lines = result.stdout.split("\n")
    assert lines[0] == "False osmesa", result.stdout + result.stderr
    if lines[1].startswith("no GL") and "offscreen rendering is unavailable" in lines[1]:
        return  # this machine cannot render offscreen at all; the import half still held
    assert lines[1] == "True 0.9", result.stdout + result.stderr


def test_open3d_and_coacd_are_imported_only_by_native():
    # One direct `import open3d` brings its visualisation stack back into every build; coacd
    # loaded before open3d breaks open3d.
    direct = []
    for path in sorted([*(REPO / "real2sim").rglob("*.py"), *(REPO / "cli").rglob("*.py")]):
        if path == REPO / "real2sim" / "native.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level
                     else [])
            direct += [f"{path.relative_to(REPO)}:{node.lineno} imports {n}" for n in names
                       if n.split(".")[0] in ("open3d", "coacd")]
    assert not direct, "use real2sim.native.load_open3d / load_coacd:\n" + "\n".join(direct)


def _product_digest(omp_threads: str, pinned: bool) -> str:
    """sha256 of a float32 product whose summation order OpenBLAS picks by thread count,
    computed in a fresh process with OMP_NUM_THREADS set, inside fixed_blas_threads or not."""
    import os

    probe = (
        "import hashlib, numpy as np\n"
        "from real2sim.native import fixed_blas_threads\n"
        "rng = np.random.default_rng(0)\n"
        "a = rng.normal(size=(10240, 32)).astype(np.float32)\n"
        "b = rng.normal(size=(32, 64)).astype(np.float32)\n"
        f"if {pinned}:\n"
        "    with fixed_blas_threads():\n"
        "        c = a @ b\n"
        "else:\n"
        "    c = a @ b\n"
        "print(hashlib.sha256(c.tobytes()).hexdigest())\n")
    env = {**os.environ, "OMP_NUM_THREADS": omp_threads, "OPENBLAS_NUM_THREADS": omp_threads}
    out = subprocess.run([sys.executable, "-c", probe], cwd=REPO, env=env, check=True,
                         capture_output=True, text=True)
    return out.stdout.strip()


def test_fixed_blas_threads_gives_one_product_whatever_the_thread_count():
    # real2sim batch runs each build with OMP_NUM_THREADS=1, build with a thread per core: the
    # completion net's products (and so the scene files) must not depend on it
    assert _product_digest("1", True) == _product_digest("3", True)


def test_fixed_blas_threads_restores_the_thread_count():
    from real2sim.native import _numpy_openblas, fixed_blas_threads

    found = _numpy_openblas()
    if found is None:
        import pytest
        pytest.skip("numpy does not use its bundled OpenBLAS here")
    setter, getter = found
    before = int(getter())
    with fixed_blas_threads(3):
        assert int(getter()) == 3
    assert int(getter()) == before

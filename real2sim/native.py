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
"""
from __future__ import annotations

import os
import sys
from types import ModuleType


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


def load_coacd(with_open3d: bool = True) -> ModuleType:
    """The coacd module, with open3d loaded before it (see the module docstring).

    with_open3d=False only in a process that never loads open3d (a decomposition pool
    worker): the clash needs both libraries, and open3d would add ~0.4 s to its start."""
    if with_open3d:
        load_open3d()  # order matters: open3d first
    import coacd

    coacd.set_log_level("error")
    return coacd


select_headless_gl()

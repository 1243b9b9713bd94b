"""The native libraries' environment and import-order facts, owned in one place.

Two facts hold for every process that uses real2sim:
- MuJoCo picks its OpenGL backend once, when `import mujoco` runs, from MUJOCO_GL. A headless
  Linux machine (no DISPLAY, no WAYLAND_DISPLAY) needs OSMesa, the only backend that works there
  without a GPU, so `select_headless_gl` defaults MUJOCO_GL to osmesa unless the user chose one.
  It runs when this module is imported, and `real2sim/__init__.py` imports it, so any
  `import real2sim...` sets it before the sim stage imports mujoco.
- Loading coacd before open3d in one process breaks open3d (their bundled native runtimes
  clash). coacd is therefore only ever imported through `load_coacd`, which loads open3d first;
  modules that use open3d import it normally.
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


def load_coacd() -> ModuleType:
    """The coacd module, with open3d loaded before it (see the module docstring)."""
    import open3d  # noqa: F401  (order matters: open3d first)
    import coacd

    coacd.set_log_level("error")
    return coacd


select_headless_gl()

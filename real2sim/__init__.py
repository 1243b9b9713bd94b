"""real2sim: one RGB-D photo of a tabletop -> a MuJoCo scene (see README.md)."""
from real2sim import native as _native  # noqa: F401  (MUJOCO_GL before any mujoco import)

"""The simulation stage: MJCF scenes built with MjSpec, placed, written and stepped in MuJoCo."""
import mujoco

# MuJoCo caches compiled mesh files by name and modification time. A repair rewrites the same
# scene folder within the same second, so a reload could reuse the previous meshes and validate
# a scene other than the one on disk (seen: one build in five of a clutter scene passing or
# failing by chance). Every MJCF this package loads is compiled from the files as they are.
mujoco.mj_setCacheCapacity(mujoco.mj_getCache(), 0)

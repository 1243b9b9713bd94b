"""Shared helpers of the synth tests (not a test module)."""
from __future__ import annotations

import numpy as np

from real2sim.synth.appearance import Lighting, Material
from real2sim.synth.render import SceneLook, SceneRaycaster



def make_raycaster(meshes_table, cfg, statics_table=()) -> SceneRaycaster:
    """A raycaster with plain grey materials, a grey table and a fixed light."""
    grey = np.full(3, 0.5, np.float32)
    look = SceneLook([Material("solid", grey, grey) for _ in meshes_table],
                     [np.eye(4) for _ in meshes_table], [None] * len(meshes_table),
                     np.full((len(statics_table), 3), 0.4, np.float32),
                     np.full((4, 4, 3), 0.6, np.float32), grey,
                     Lighting(np.array([0.0, 0.0, 1.0], np.float32), 0.4, 0.8,
                              np.ones(3, np.float32)))
    return SceneRaycaster(list(meshes_table), list(statics_table), look, cfg)

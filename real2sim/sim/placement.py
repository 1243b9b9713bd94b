"""What the scene writer does to placed objects before the spec is built, in order:
infer the support graph (sim/support.py), lower objects nothing holds from below onto what is
under them and infer again (sim/drop.py), footprint bases for objects on the table
(sim/support.py), support pads under objects resting on another (sim/pads.py)."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from real2sim.config import SceneConfig
from real2sim.sim.drop import drop_unsupported
from real2sim.sim.pads import add_support_pads
from real2sim.sim.scene import SceneObject
from real2sim.sim.support import add_footprint_bases, infer_supports
from real2sim.types import TablePlane


def prepare_contacts(placed: list[SceneObject], table: TablePlane, cfg: SceneConfig,
                     statics: Sequence, points_table: list[np.ndarray]) -> list[SceneObject]:
    """Copies of `placed` (table frame, after overlap resolution) with support, drops, bases
    and pads. points_table: one (N, 3) observed point array per object, table frame, metres."""
    placed, dropped = drop_unsupported(infer_supports(placed, table, cfg, statics), table, cfg,
                                       statics)
    if dropped:
        placed = infer_supports(placed, table, cfg, statics)
    return add_support_pads(add_footprint_bases(placed, points_table))

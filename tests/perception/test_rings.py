"""The arcs of a thin ring lying on the table are one object (perception/rings.py)."""
import numpy as np
import pytest

from perception_scenes import Cup, Scene, render_scene
from real2sim.config import PerceptionConfig
from real2sim.perception.geometric import perceive_geometric
from real2sim.perception.rings import traces_a_circle

LID = Cup((0.0, 0.0), 0.042, 0.011, 0.0015, 0.001, (0.8, 0.5, 0.2))  # a tin's lid, open side up
VIEWS = [((0.0, -0.45, 0.42), (320, 240), 280.0),  # close: the two arcs are two objects
         ((0.0, -0.6, 0.5), (320, 240), 280.0),  # each arc under the size bar: lost
         ((0.0, -0.8, 0.6), (640, 480), 560.0)]


def _objects(view, ring_arcs: bool):
    eye, size, focal = view
    frame, _, _ = render_scene(Scene(shapes=[LID], eye=eye, size=size, focal_px=focal),
                               noise_m=0.001)
    return perceive_geometric(frame, PerceptionConfig(ring_arcs=ring_arcs),
                              complete=False).objects


@pytest.mark.parametrize("view", VIEWS)
def test_a_lid_lying_open_side_up_is_one_object_of_its_size(view):
    objects = _objects(view, ring_arcs=True)
    assert len(objects) == 1
    assert abs(float(np.sort(objects[0].box.extents[:2])[-1]) - 0.084) < 0.01
    assert len(_objects(view, ring_arcs=False)) != 1  # lost, or two arcs: the join is what works


def _arc(radius, start_deg, stop_deg, n=200, centre=(0.0, 0.0), seed=0):
    angle = np.radians(np.linspace(start_deg, stop_deg, n))
    noise = np.random.default_rng(seed).normal(0, 0.0008, n)
    return np.column_stack([centre[0] + (radius + noise) * np.cos(angle),
                            centre[1] + (radius + noise) * np.sin(angle)])


def test_two_arcs_of_one_circle_trace_it_and_other_shapes_do_not():
    assert traces_a_circle(np.vstack([_arc(0.04, 20, 160), _arc(0.04, 200, 340)]))
    assert not traces_a_circle(_arc(0.04, 20, 160))  # half a ring: not enough of it
    rng = np.random.default_rng(1)  # a filled disc: its points are not on its rim
    disc = rng.uniform(-0.04, 0.04, (2000, 2))
    assert not traces_a_circle(disc[np.linalg.norm(disc, axis=1) < 0.04])
    assert not traces_a_circle(np.vstack([_arc(0.04, 20, 160),  # two rings' arcs
                                          _arc(0.03, 200, 340, centre=(0.01, 0.0))]))
    assert not traces_a_circle(np.vstack([_arc(0.2, 20, 160), _arc(0.2, 200, 340)]))

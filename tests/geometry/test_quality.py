import pytest
import trimesh

from real2sim.geometry.quality import inside_convex, measure_decomposition


def test_exact_cover_has_iou_one():
    box = trimesh.creation.box([0.1, 0.06, 0.04])
    q = measure_decomposition(box, [box.convex_hull])
    assert q["iou"] == pytest.approx(1.0, abs=1e-3)  # ray-based contains misses a few
    assert q["volume_ratio"] == pytest.approx(1.0)
    assert q["parts"] == 1


def test_half_cover_has_iou_one_half():
    box = trimesh.creation.box([0.1, 0.1, 0.1])
    half = trimesh.creation.box([0.05, 0.1, 0.1])
    half.apply_translation([0.025, 0, 0])
    q = measure_decomposition(box, [half], samples=20000, seed=1)
    assert q["iou"] == pytest.approx(0.5, abs=0.02)
    assert q["volume_ratio"] == pytest.approx(0.5)


def test_hull_excess_shows_in_ratio():
    box = trimesh.creation.box([0.1, 0.1, 0.1])
    big = trimesh.creation.box([0.12, 0.12, 0.12])
    q = measure_decomposition(box, [big])
    assert q["volume_ratio"] == pytest.approx(1.728)
    assert q["iou"] == pytest.approx(1 / 1.728, abs=0.02)


def test_inside_convex_tells_inside_from_outside():
    box = trimesh.creation.box([1.0, 1.0, 1.0])
    inside = inside_convex(__import__("numpy").array([[0.0, 0, 0], [0.6, 0, 0]]), box)
    assert inside.tolist() == [True, False]

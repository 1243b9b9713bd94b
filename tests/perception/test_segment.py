import dataclasses

import numpy as np

from perception_scenes import Box, Cylinder, Scene, render_scene
from real2sim.config import PerceptionConfig
from real2sim.perception.backproject import backproject_depth
from real2sim.perception.plane import fit_support_plane
from real2sim.transforms import transform_points
from real2sim.perception.segment import build_grid_edges, chroma, segment_objects

CFG = PerceptionConfig()


def segment(scene: Scene, noise_m: float = 0.0, cfg: PerceptionConfig = CFG):
    frame, gt_labels, _ = render_scene(scene, noise_m=noise_m)
    points, colors, idx = backproject_depth(frame)
    table = fit_support_plane(points, colors, frame, cfg)
    points_table = transform_points(table.table_from_cam, points)
    objects = segment_objects(points_table, colors, idx, table, frame, cfg)
    masks = []
    for members in objects:
        mask = np.zeros(gt_labels.size, bool)
        mask[idx[members]] = True
        masks.append(mask.reshape(gt_labels.shape))
    return masks, gt_labels


def best_iou(mask: np.ndarray, gt_labels: np.ndarray) -> tuple[int, float]:
    ious = [(k, (mask & (gt_labels == k)).sum() / (mask | (gt_labels == k)).sum())
            for k in range(1, gt_labels.max() + 1)]
    return max(ious, key=lambda kv: kv[1])


def test_touching_boxes_of_different_colour_come_apart(two_touching_boxes):
    masks, gt = segment(two_touching_boxes)
    assert len(masks) == 2
    matches = [best_iou(m, gt) for m in masks]
    assert sorted(k for k, _ in matches) == [1, 2]
    # the bottom few millimetres sit below above_table_min_m, hence not 1.0
    assert all(iou > 0.85 for _, iou in matches)


def test_black_box_flush_against_a_red_one_comes_apart():
    # Tops level, faces flush: only colour tells them apart, and black against dark red (RGB
    # distance 0.5) is under the RGB budget; the chroma cut separates them. (Whether such a
    # flush pair is then one two-coloured object is the colour judge's call, off here:
    # tests/perception/test_colour_joins.py.)
    scene = Scene(shapes=[Box((-0.04, 0.0), (0.08, 0.06, 0.05), 0.0, (0.55, 0.05, 0.08)),
                          Box((0.04, 0.0), (0.08, 0.06, 0.05), 0.0, (0.05, 0.05, 0.06))])
    edge_test_only = dataclasses.replace(CFG, colour_join="off")
    masks, gt = segment(scene, cfg=edge_test_only)
    assert sorted(best_iou(m, gt)[0] for m in masks) == [1, 2]
    assert len(segment(scene, cfg=dataclasses.replace(edge_test_only, chroma_cut=0.0))[0]) == 1


def test_chroma_ignores_shading_and_greys_dark_pixels():
    lit, shaded = np.array([[0.8, 0.1, 0.15]]), np.array([[0.4, 0.05, 0.075]])
    black, grey = np.array([[0.05, 0.06, 0.04]]), np.array([[0.5, 0.5, 0.5]])
    assert np.linalg.norm(chroma(lit) - chroma(shaded)) < 0.3 < CFG.chroma_cut
    assert np.linalg.norm(chroma(black) - chroma(grey)) < 0.2
    assert np.linalg.norm(chroma(lit) - chroma(black)) > 2 * CFG.chroma_cut


def test_same_colour_boxes_apart_in_space_are_two_objects():
    scene = Scene(shapes=[Box((-0.08, 0.0), (0.06, 0.06, 0.06), 0.0, (0.3, 0.3, 0.8)),
                          Cylinder((0.08, 0.02), 0.03, 0.09, (0.3, 0.3, 0.8))])
    masks, gt = segment(scene, noise_m=0.001)
    assert len(masks) == 2
    assert all(best_iou(m, gt)[1] > 0.8 for m in masks)


def test_textured_object_stays_whole():
    # a box with a tiny different-coloured sticker on its top face
    scene = Scene(shapes=[Box((0.0, 0.0), (0.1, 0.08, 0.06), 0.0, (0.9, 0.8, 0.1)),
                          Box((0.0, 0.0), (0.012, 0.012, 0.0605), 0.0, (0.1, 0.1, 0.9))])
    masks, _ = segment(scene)
    assert len(masks) == 1


def test_small_blobs_are_noise():
    scene = Scene(shapes=[Box((0.0, 0.0), (0.1, 0.06, 0.06), 0.0, (0.9, 0.1, 0.1)),
                          Box((0.15, 0.1), (0.012, 0.012, 0.012), 0.0, (0.1, 0.9, 0.1))])
    masks, gt = segment(scene)
    assert len(masks) == 1 and best_iou(masks[0], gt)[0] == 1


def test_bare_table_has_no_objects():
    masks, _ = segment(Scene(), noise_m=0.001)
    assert masks == []


def test_grid_edges_link_neighbours_only():
    idx = np.array([0, 1, 5, 7])  # on a 4 x 5 image: (0,0) (0,1) (1,0) (1,2)
    edges = {tuple(sorted(e)) for e in build_grid_edges(idx, (4, 5)).tolist()}
    assert (0, 1) in edges and (0, 2) in edges and (1, 2) in edges and (1, 3) in edges
    assert (0, 3) not in edges



def test_split_leaks_keeps_whole_objects_whole(two_touching_boxes):
    # The option (perception/regions.py) splits only between object-sized regions: a sticker
    # stays on its box, a plain box stays one, two touching boxes stay two.
    cfg = dataclasses.replace(CFG, split_leaks=True)
    sticker = Scene(shapes=[Box((0.0, 0.0), (0.1, 0.08, 0.06), 0.0, (0.9, 0.8, 0.1)),
                            Box((0.0, 0.0), (0.012, 0.012, 0.0605), 0.0, (0.1, 0.1, 0.9))])
    assert len(segment(sticker, cfg=cfg)[0]) == 1
    plain = Scene(shapes=[Box((0.0, 0.0), (0.1, 0.08, 0.06), 0.0, (0.9, 0.8, 0.1))])
    assert len(segment(plain, noise_m=0.001, cfg=cfg)[0]) == 1
    masks, gt = segment(two_touching_boxes, cfg=cfg)
    assert sorted(best_iou(m, gt)[0] for m in masks) == [1, 2]

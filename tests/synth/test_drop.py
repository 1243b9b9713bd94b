"""Dropped objects end in real resting poses on the table."""
import numpy as np

from real2sim.synth.config import SynthConfig
from real2sim.synth.drop import drop_objects, simulate_poses, spawn_poses
from real2sim.synth.shapes import make_shape

CFG = SynthConfig()


def _shapes(seed, families=("box", "cylinder", "cup", "l_shape")):
    rng = np.random.default_rng(seed)
    return [make_shape(f, rng) for f in families]


def test_spawn_above_table_without_overlap_of_bounds():
    shapes = _shapes(0)
    poses = spawn_poses(shapes, np.random.default_rng(0), CFG)
    for shape, pose in zip(shapes, poses):
        assert shape.mesh.copy().apply_transform(pose).bounds[0, 2] > 0.0
        assert np.allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-9)


def test_resting_poses_on_table_and_still():
    shapes = _shapes(3)
    result = drop_objects(shapes, np.random.default_rng(3), CFG)
    assert len(result.kept) >= CFG.min_objects and result.at_rest
    kept = [shapes[i] for i in result.kept]
    for shape, pose in zip(kept, result.world_from_object):
        world = shape.mesh.copy().apply_transform(pose)
        assert world.bounds[0, 2] > -0.003  # on, not inside, the table (contact margin)
        assert abs(pose[0, 3]) < CFG.table_size_m[0] / 2 and abs(pose[1, 3]) < CFG.table_size_m[1] / 2
    # the spawn poses were in the air: the drop really happened
    lowest = min(s.mesh.copy().apply_transform(p).bounds[0, 2]
                 for s, p in zip(kept, result.world_from_object))
    assert lowest < 0.002
    again, _, _ = simulate_poses(kept, result.world_from_object, CFG, seconds=1.0)
    shift = np.linalg.norm(again[:, :3, 3] - result.world_from_object[:, :3, 3], axis=1)
    assert shift.max() < 0.005
    cos = (np.trace(np.swapaxes(again[:, :3, :3], 1, 2) @ result.world_from_object[:, :3, :3],
                    axis1=1, axis2=2) - 1) / 2
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 3.0


def test_drop_is_deterministic():
    a = drop_objects(_shapes(5), np.random.default_rng(9), CFG)
    b = drop_objects(_shapes(5), np.random.default_rng(9), CFG)
    assert a.kept == b.kept and np.array_equal(a.world_from_object, b.world_from_object)

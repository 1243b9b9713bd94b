import dataclasses

import numpy as np
import pytest

from real2sim.config import CollisionConfig, MeshConfig
from real2sim.errors import GeometryError
from real2sim.geometry.object import build_objects_geometry
from real2sim.geometry.repair import is_solid


def test_sphere_object_has_consistent_geometry(grids, dec_cfg):
    geom, = build_objects_geometry([grids.sphere(16, 5.0)], ["object_00"], MeshConfig(), dec_cfg,
                                   500.0, CollisionConfig(mode="mesh"))
    assert is_solid(geom.visual)
    assert geom.flags == [] and geom.primitive is None
    # Mass comes from the hulls written; they hold the mesh's volume within a few per cent.
    assert geom.mass.mass == pytest.approx(500.0 * geom.visual.volume, rel=0.05)
    np.testing.assert_allclose(geom.mass.com, 0.0, atol=2e-4)  # centred sphere
    assert geom.collision_parts and all(p.is_convex for p in geom.collision_parts)


def test_many_objects_keep_order_and_names(grids, dec_cfg, monkeypatch):
    # Record the name each per-object step receives with each mesh, so a shuffled or
    # default-named ("object") call is caught, not only a shuffled result.
    import real2sim.geometry.object as geometry_object
    from real2sim.geometry.decompose import DecompositionBatch
    mass_calls, decompose_calls = [], []
    real_mass, real_add = geometry_object.compute_mass_properties, DecompositionBatch.add

    def mass_spy(mesh, density, name="object"):
        props = real_mass(mesh, density, name)
        mass_calls.append((name, props.volume_m3))
        return props

    def add_spy(batch, mesh, name="object"):
        decompose_calls.append((name, mesh.volume))
        return real_add(batch, mesh, name)

    monkeypatch.setattr(geometry_object, "compute_mass_properties", mass_spy)
    monkeypatch.setattr(DecompositionBatch, "add", add_spy)
    names = ["object_02", "object_00", "object_01"]  # not sorted: order must come from input
    shapes = [grids.box((4, 4, 4)), grids.l_shape(), grids.box((8, 4, 3))]
    geoms = build_objects_geometry(shapes, names, MeshConfig(),
                                   dataclasses.replace(dec_cfg, workers=1), 800.0,
                                   CollisionConfig(mode="mesh"))
    volumes = [g.visual.volume for g in geoms]
    v = grids.voxel_m ** 3
    assert volumes[0] == pytest.approx(64 * v, rel=0.15)
    assert volumes[2] == pytest.approx(96 * v, rel=0.15)
    assert len(geoms[1].collision_parts) >= 2
    assert [n for n, _ in mass_calls] == names
    np.testing.assert_allclose([v for _, v in mass_calls], volumes, rtol=1e-9)
    assert [n for n, _ in decompose_calls] == names
    np.testing.assert_allclose([v for _, v in decompose_calls], volumes, rtol=1e-9)


def test_auto_collision_writes_a_primitive_only_where_it_fits(grids, dec_cfg):
    box, l_shape = build_objects_geometry(
        [grids.box((20, 14, 10)), grids.l_shape()], ["object_00", "object_01"], MeshConfig(),
        dataclasses.replace(dec_cfg, workers=1), [500.0, 900.0])
    assert box.primitive is not None and box.primitive.kind == "box"
    assert box.mass.mass == pytest.approx(500.0 * 8 * np.prod(box.primitive.size))
    assert l_shape.primitive is None and l_shape.primitive_fit is not None
    assert not l_shape.primitive_fit.accepted and len(l_shape.collision_parts) >= 2
    assert l_shape.mass.mass == pytest.approx(900.0 * l_shape.visual.volume, rel=0.05)


def test_a_box_not_allowed_a_primitive_gets_hulls(grids, dec_cfg):
    box, = build_objects_geometry([grids.box((20, 14, 10))], ["object_00"], MeshConfig(),
                                  dataclasses.replace(dec_cfg, workers=1), 500.0,
                                  primitive_allowed=[False])
    assert box.primitive is None and box.primitive_fit.accepted  # it fits, it is not written
    assert box.collision_parts and box.mass.mass == pytest.approx(500.0 * box.visual.volume,
                                                                  rel=0.05)



def test_empty_object_raises_with_its_name(grids, dec_cfg):
    empty = grids.centred(np.zeros((8, 8, 8), np.float32))
    with pytest.raises(GeometryError, match="object_01"):
        build_objects_geometry([grids.sphere(12, 4.0), empty], ["object_00", "object_01"],
                               MeshConfig(), dec_cfg, 500.0)

import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from real2sim.config import CollisionConfig
from real2sim.errors import ConfigError
from real2sim.geometry.primitives import (_lowest_z, check_collision_config, fit_primitive,
                                          primitive_mass_properties,
                                          primitive_mesh, primitive_volume)
from real2sim.sim.quaternions import quat_from_matrix

AUTO = CollisionConfig()


def _mug() -> trimesh.Trimesh:
    """A 40 mm radius cup with a 6 mm wall, an open top and a handle (a box on its side)."""
    outer = trimesh.creation.cylinder(radius=0.04, height=0.09, sections=48)
    inner = trimesh.creation.cylinder(radius=0.034, height=0.09, sections=48)
    inner.apply_translation([0, 0, 0.008])
    handle = trimesh.creation.box([0.03, 0.012, 0.06])
    handle.apply_translation([0.052, 0, 0])
    return trimesh.boolean.union([outer.difference(inner, engine="manifold"), handle],
                                 engine="manifold")


def test_box_and_can_get_their_primitive_and_a_mug_does_not():
    box = fit_primitive(trimesh.creation.box([0.12, 0.08, 0.05]), AUTO)
    assert box.accepted and box.kind == "box" and box.rms_m < 1e-6
    np.testing.assert_allclose(box.size, [0.06, 0.04, 0.025], atol=1e-6)
    can = trimesh.creation.cylinder(radius=0.033, height=0.12, sections=64)
    can.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))  # lying
    fit = fit_primitive(can, AUTO)
    assert fit.accepted and fit.kind == "cylinder" and fit.rms_m < 1e-3
    np.testing.assert_allclose(fit.rotation_body[:, 2], [1, 0, 0], atol=1e-9)  # axis along x
    assert not fit_primitive(_mug(), AUTO).accepted


def test_mesh_mode_fits_nothing_and_bad_mode_is_refused():
    assert fit_primitive(trimesh.creation.box([0.1] * 3), CollisionConfig(mode="mesh")) is None
    with pytest.raises(ConfigError, match="auto, primitive, mesh"):
        fit_primitive(trimesh.creation.box([0.1] * 3), CollisionConfig(mode="hull"))


@pytest.mark.parametrize("kind, size", [("box", [0.03, 0.02, 0.01]), ("cylinder", [0.02, 0.05, 0]),
                                        ("sphere", [0.03, 0, 0]), ("capsule", [0.015, 0.04, 0])])
def test_primitive_mass_and_inertia_equal_mujocos(kind, size):
    fit = fit_primitive(trimesh.creation.box([0.06, 0.04, 0.1]), AUTO)
    fit.kind, fit.size = kind, np.array(size, float)
    fit.pos_body = np.array([0.01, -0.02, 0.005])
    density = 730.0
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body(name="b")
    body.add_freejoint()
    body.add_geom(type=getattr(mujoco.mjtGeom, f"mjGEOM_{kind.upper()}"), size=size,
                  pos=fit.pos_body, quat=quat_from_matrix(fit.rotation_body), density=density)
    model = spec.compile()
    ours = primitive_mass_properties(fit, density)
    assert ours.mass == pytest.approx(model.body_mass[1], rel=1e-9)
    np.testing.assert_allclose(ours.com, model.body_ipos[1], atol=1e-12)
    np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(ours.inertia)),
                               np.sort(model.body_inertia[1]), rtol=1e-6)
    mesh = primitive_mesh(fit)
    assert mesh.is_convex and mesh.volume == pytest.approx(primitive_volume(kind, fit.size),
                                                           rel=0.05)


def test_observed_points_veto_a_box_for_a_ball_completed_boxy():
    # The carving completes a ball's unseen half flat: the mesh fits a box, the photo does not.
    boxy = trimesh.creation.box([0.06, 0.06, 0.06])
    rng = np.random.default_rng(0)
    seen = rng.normal(size=(400, 3))
    seen = 0.03 * seen / np.linalg.norm(seen, axis=1, keepdims=True)
    seen = seen[seen[:, 2] > 0.01]  # the visible cap of a 30 mm ball
    alone = fit_primitive(boxy, AUTO)
    assert alone.accepted and alone.kind == "box"
    fit = fit_primitive(boxy, AUTO, observed_body=seen)
    assert not (fit.accepted and fit.kind == "box")


def _visible(mesh: trimesh.Trimesh, toward: np.ndarray, count: int = 600) -> np.ndarray:
    """Surface points of mesh whose normals face `toward` (a camera direction), seeded."""
    points, faces = trimesh.sample.sample_surface(mesh, 4 * count, seed=0)
    seen = points[mesh.face_normals[faces] @ toward > 0.2]
    return seen[:count]


def test_refinement_fits_a_box_whose_frame_is_a_few_degrees_off():
    # The min-volume box of a partial view is turned and shifted a little against the real
    # box; the candidate at the mesh's bounds then misses the observed faces by millimetres.
    truth = trimesh.creation.box([0.12, 0.08, 0.06])
    turn = trimesh.transformations.rotation_matrix(np.radians(4.0), [0, 0, 1])
    truth.apply_transform(turn)
    truth.apply_translation([0.003, -0.002, 0.0])
    seen = _visible(truth, np.array([0.5, -0.6, 0.6]))
    fit = fit_primitive(truth, AUTO, observed_body=seen)
    assert fit.accepted and fit.kind == "box"
    assert fit.observed_median_m < 5e-4 and fit.rms_m < 1e-3
    np.testing.assert_allclose(np.sort(2 * fit.size), [0.06, 0.08, 0.12], atol=1.5e-3)


def test_a_standing_can_seen_from_the_side_is_a_cylinder_not_a_box():
    can = trimesh.creation.cylinder(radius=0.033, height=0.12, sections=64)
    seen = _visible(can, np.array([0.0, -0.8, 0.6]))
    seen = seen + np.random.default_rng(1).normal(scale=0.0008, size=seen.shape)  # sensor noise
    fit = fit_primitive(can, AUTO, observed_body=seen)
    assert fit.accepted and fit.kind == "cylinder"
    assert fit.size[0] == pytest.approx(0.033, abs=1e-3)
    assert fit.observed_p90_m < 3e-3


def test_a_mug_seen_from_the_camera_gets_no_primitive():
    mug = _mug()
    fit = fit_primitive(mug, AUTO, observed_body=_visible(mug, np.array([0.6, -0.5, 0.6])))
    assert not fit.accepted


def test_fit_is_deterministic():
    can = trimesh.creation.cylinder(radius=0.03, height=0.1, sections=48)
    seen = _visible(can, np.array([0.0, -0.8, 0.6]))
    a, b = fit_primitive(can, AUTO, seen), fit_primitive(can.copy(), AUTO, seen.copy())
    assert a.kind == b.kind and np.array_equal(a.size, b.size)
    assert np.array_equal(a.pos_body, b.pos_body) and np.array_equal(a.rotation_body,
                                                                      b.rotation_body)


@pytest.mark.parametrize("field", ["max_rms_m", "max_observed_median_m", "max_observed_p90_m",
                                   "max_volume_rtol"])
def test_non_positive_tolerance_is_refused(field):
    with pytest.raises(ConfigError, match=f"collision.{field} = 0"):
        fit_primitive(trimesh.creation.box([0.1] * 3), CollisionConfig(**{field: 0.0}))


@pytest.mark.parametrize("kind", ["box", "cylinder", "sphere", "capsule"])
def test_lowest_point_of_a_turned_primitive_is_that_of_its_mesh(kind):
    size = {"box": [0.03, 0.02, 0.01], "cylinder": [0.02, 0.05, 0], "sphere": [0.03, 0, 0],
            "capsule": [0.015, 0.04, 0]}[kind]
    fit = fit_primitive(trimesh.creation.box([0.06, 0.04, 0.1]), AUTO)
    fit.kind, fit.size, fit.pos_body = kind, np.array(size, float), np.array([0.0, 0.0, 0.02])
    fit.rotation_body = trimesh.transformations.rotation_matrix(0.6, [1, 2, 0.5])[:3, :3]
    lowest = primitive_mesh(fit).bounds[0, 2]
    tolerance = 1e-6 if kind == "box" else 1e-3  # the round ones are meshed as polygons
    assert _lowest_z(kind, fit.size, fit.pos_body, fit.rotation_body) == pytest.approx(
        lowest, abs=tolerance)


def test_a_refined_primitive_does_not_sink_below_the_mesh_it_stands_on():
    # A ball completed flat where the table hid its bottom: the sphere that fits it would
    # reach 5 mm into the table; it is raised onto the flat base instead.
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    flat = trimesh.intersections.slice_mesh_plane(ball, [0, 0, 1], [0, 0, -0.025], cap=True)
    seen = _visible(flat, np.array([0.0, -0.7, 0.7]))
    fit = fit_primitive(flat, CollisionConfig(mode="primitive"), observed_body=seen)
    assert _lowest_z(fit.kind, fit.size, fit.pos_body, fit.rotation_body) >= \
        flat.bounds[0, 2] - 1e-9


def test_a_fit_that_sank_below_its_base_is_refitted_standing_on_it():
    # The same flat-bottomed ball: raised alone, the sunk sphere kept its size and failed the
    # tolerances (no primitive); refitted with its base held, a round primitive fits.
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    flat = trimesh.intersections.slice_mesh_plane(ball, [0, 0, 1], [0, 0, -0.025], cap=True)
    seen = _visible(flat, np.array([0.0, -0.7, 0.7]))
    fit = fit_primitive(flat, CollisionConfig(), observed_body=seen)
    assert fit.accepted and fit.kind in ("sphere", "capsule")
    assert _lowest_z(fit.kind, fit.size, fit.pos_body, fit.rotation_body) == pytest.approx(
        flat.bounds[0, 2], abs=1e-6)
    assert fit.observed_median_m < 0.001


LEARNED = Path(__file__).parent / "data" / "learned_fits.npz"


def _learned(name: str) -> tuple[trimesh.Trimesh, np.ndarray]:
    """A completed mesh and its observed points (box frame) as the default build made them
    on a training scene (build/c12/train, session 10); the observed points strided to 1,200."""
    data = np.load(LEARNED)
    mesh = trimesh.Trimesh(data[f"{name}_vertices"].astype(float), data[f"{name}_faces"],
                           process=False)
    return mesh, data[f"{name}_observed"].astype(float)


@pytest.mark.parametrize("name", ["coke_can", "pepsi_can"])
def test_a_can_whose_completed_back_is_bumpy_is_still_a_cylinder(name):
    # Lying cans: the observed side fits a cylinder within sensor noise, the completion's
    # hidden side is 3.5-5 mm RMS off it (3.5 mm used to veto the cylinder; the pepsi can's
    # box also ranked first when the larger of the two errors decided).
    mesh, seen = _learned(name)
    fit = fit_primitive(mesh, AUTO, observed_body=seen)
    assert fit.accepted and fit.kind == "cylinder"
    assert fit.observed_median_m <= AUTO.max_observed_median_m


def test_a_lidar_whose_side_bulges_from_its_box_gets_hulls():
    # A scanner head on a block: median 1.4 mm from the best box, but a tenth of the observed
    # points lie over 4 mm from it (6 mm used to let it pass).
    mesh, seen = _learned("lidar")
    fit = fit_primitive(mesh, AUTO, observed_body=seen)
    assert not fit.accepted and fit.observed_p90_m > AUTO.max_observed_p90_m


def test_observed_bars_rise_with_the_measured_depth_noise_never_fall():
    from real2sim.geometry.primitives import tolerances_for_noise
    cfg = CollisionConfig()
    quiet = tolerances_for_noise(cfg, (0.0005, 0.0015))
    assert (quiet.max_observed_median_m, quiet.max_observed_p90_m) == (
        cfg.max_observed_median_m, cfg.max_observed_p90_m)
    noisy = tolerances_for_noise(cfg, (0.002, 0.005))
    assert noisy.max_observed_median_m == pytest.approx(cfg.noise_scale * 0.002)
    assert noisy.max_observed_p90_m == pytest.approx(cfg.noise_scale * 0.005)
    assert noisy.max_rms_m == cfg.max_rms_m and noisy.max_volume_rtol == cfg.max_volume_rtol
    fixed = tolerances_for_noise(dataclasses.replace(cfg, noise_scale=0.0), (0.002, 0.005))
    assert fixed.max_observed_median_m == cfg.max_observed_median_m


def test_negative_noise_scale_is_refused():
    with pytest.raises(ConfigError, match="noise_scale"):
        check_collision_config(CollisionConfig(noise_scale=-1.0))


def test_a_fit_within_the_fixed_bars_beats_one_accepted_only_for_the_noise(monkeypatch):
    # A real can (deepim_demo_000001): its box fit passed the noise-raised bars with a lower
    # error than its cylinder, which passed the fixed ones; the cylinder must stay.
    import real2sim.geometry.primitives as primitives
    from real2sim.types import CollisionPrimitive

    def fake(kind, rms, median, p90):
        return CollisionPrimitive(kind=kind, size=np.array([0.03, 0.05, 0.0]),
                                  pos_body=np.zeros(3), rotation_body=np.eye(3), rms_m=rms,
                                  volume_error=0.02, accepted=False, observed_median_m=median,
                                  observed_p90_m=p90)

    def candidates(mesh, cfg, observed):
        found = [fake("box", 0.0028, 0.0018, 0.0055), fake("cylinder", 0.0045, 0.0014, 0.0038)]
        for fit in found:
            fit.accepted = primitives.meets_tolerances(fit, cfg)
        return found

    monkeypatch.setattr(primitives, "primitive_candidates", candidates)
    mesh = trimesh.creation.cylinder(0.03, 0.1)
    assert fit_primitive(mesh, CollisionConfig(), None, (0.0015, 0.0039)).kind == "cylinder"
    # with no cylinder within the fixed bars, the box accepted for the noise is written
    monkeypatch.setattr(primitives, "primitive_candidates", lambda m, c, o: candidates(
        m, c, o)[:1])
    chosen = fit_primitive(mesh, CollisionConfig(), None, (0.0015, 0.0039))
    assert chosen.kind == "box" and chosen.accepted
    assert not fit_primitive(mesh, CollisionConfig(), None).accepted  # quiet camera: refused

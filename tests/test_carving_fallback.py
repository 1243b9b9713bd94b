"""The learned backend's fallback to the carving for objects whose learned shape does not
stand (pipeline._carving_fallback), with a stand-in for the geometry-to-validation chain."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from real2sim.config import BuildConfig
from real2sim.pipeline import CARVING_FALLBACK, PRIMITIVE_FALLBACK, _carving_fallback
from real2sim.types import (ObjectEstimate, OccupancyGrid, OrientedBox, PerceptionResult,
                            StabilityReport)


def estimate(tag: float, learned: bool) -> ObjectEstimate:
    """An object whose box centre x is `tag` (learned) or `tag + 100` (its carving)."""
    def box(x):
        return OrientedBox(center=np.array([x, 0.0, 0.0]), rotation=np.eye(3),
                           extents=np.full(3, 0.05))
    grid = OccupancyGrid(occupancy=np.ones((2, 2, 2), np.float32), origin_box=np.zeros(3),
                         voxel_size=0.01)
    return ObjectEstimate(points_table=np.zeros((1, 3)), colors=np.zeros((1, 3)),
                          pixel_indices=np.zeros(1, int), box=box(tag), grid=grid,
                          flags=["learned_completion"] if learned else [],
                          carved=(box(tag + 100.0), grid) if learned else None)


def report(moved: set[str]) -> StabilityReport:
    names = [f"object_{i:02d}" for i in range(3)]
    return StabilityReport(passed=not moved, seconds=2.0,
                           translation_m={n: 0.05 if n in moved else 0.0 for n in names},
                           rotation_deg={n: 0.0 for n in names}, max_penetration_m=0.0,
                           warnings=[], has_nan=False, settled_poses={})


def placed(perceived, pushed: set[int] = frozenset()) -> list[SimpleNamespace]:
    """Scene objects at their boxes' poses; those in pushed 5 cm further along y."""
    out = []
    for i, est in enumerate(perceived.objects):
        pose = est.box.table_from_box()
        if i in pushed:
            pose[1, 3] += 0.05
        out.append(SimpleNamespace(name=f"object_{i:02d}", table_from_body=pose,
                                   geometry=SimpleNamespace(primitive=None)))
    return out


def fake_assemble(stands_when_carved: set[int], calls: list, pushed_when_learned=()):
    """Stand-in for pipeline._assemble: object i moves unless it is carved (x >= 100) or
    not in stands_when_carved; objects of pushed_when_learned are pushed 5 cm while learned."""
    def assemble(perceived):
        carved = {i for i, o in enumerate(perceived.objects) if o.box.center[0] >= 100}
        calls.append(carved)
        moved = {f"object_{i:02d}" for i in stands_when_carved - carved}
        objects = placed(perceived, set(pushed_when_learned) - carved)
        return perceived, "scene.xml", objects, report(moved), {"repaired": False}
    return assemble


def fallback(calls: list, *args, restored: list | None = None):
    """_carving_fallback whose scene files are the name of the attempt that wrote them
    (calls[-1]); `restored` collects the files put back."""
    restored = [] if restored is None else restored
    return _carving_fallback(*args, keep=lambda: calls[-1], put_back=restored.append)


def perceived(learned=(True, True, True)) -> PerceptionResult:
    return PerceptionResult(table=None, objects=[estimate(i, ok) for i, ok in enumerate(learned)],
                            labels=np.zeros((1, 1), np.int32))


def test_only_the_moved_learned_object_is_rebuilt_from_its_carving():
    calls = []
    first = perceived()
    assemble = fake_assemble({1}, calls)
    restored = []
    result, defaults_run = fallback(calls, first, assemble(first)[1:], assemble, BuildConfig(),
                                    restored=restored)
    perception, _, _, stability, checks = result
    assert stability.passed and calls == [set(), {1}]
    assert restored == []  # the scene kept is the one written last
    assert checks["carving_fallback"] == ["object_01"]
    estimates = perception.objects
    assert CARVING_FALLBACK in estimates[1].flags
    assert "learned_completion" not in estimates[1].flags
    assert estimates[1].carved is None and estimates[1].latent is None
    assert estimates[0].flags == ["learned_completion"]  # the others keep their learned shape
    assert first.objects[1].box.center[0] == 1  # the input is not changed in place


def test_a_learned_object_pushed_from_its_photographed_pose_is_reverted():
    calls = []
    first = perceived()
    assemble = fake_assemble(set(), calls, pushed_when_learned={2})
    result, defaults_run = fallback(calls, first, assemble(first)[1:], assemble, BuildConfig())
    assert calls == [set(), {2}] and result[4]["carving_fallback"] == ["object_02"]


def test_every_learned_object_is_reverted_when_the_moved_ones_are_not_enough():
    calls = []
    first = perceived()
    # object 2 moves until object 0 (which itself stands) is carved too: a neighbour's shape
    assemble = fake_assemble({2}, calls)

    def coupled(p):
        out = assemble(p)
        carved = calls[-1]
        moved = set() if {0, 2} <= carved else {"object_02"}
        return (*out[:3], report(moved), out[4])

    result, defaults_run = fallback(calls, first, coupled(first)[1:], coupled, BuildConfig())
    assert calls == [set(), {2}, {0, 1, 2}]
    assert result[3].passed and result[4]["carving_fallback"] == ["object_00", "object_01",
                                                                   "object_02"]


def test_a_primitive_that_does_not_stand_gives_way_to_hulls_before_any_carving():
    # Object 1 got a box collider and tips; its hulls (same learned shape) stand.
    calls = []

    def assemble(perceived):
        hulls = {i for i, o in enumerate(perceived.objects) if PRIMITIVE_FALLBACK in o.flags}
        carved = {i for i, o in enumerate(perceived.objects) if o.box.center[0] >= 100}
        calls.append((hulls, carved))
        objects = placed(perceived)
        for i, obj in enumerate(objects):
            obj.geometry = SimpleNamespace(primitive="box" if i == 1 and i not in hulls else None)
        moved = set() if 1 in hulls | carved else {"object_01"}
        return perceived, "scene.xml", objects, report(moved), {"repaired": False}

    first = perceived()
    result, _ = fallback(calls, first, assemble(first)[1:], assemble, BuildConfig())
    perception, _, objects, stability, checks = result
    assert stability.passed and calls == [(set(), set()), ({1}, set())]
    assert checks["primitive_fallback"] == ["object_01"] and "carving_fallback" not in checks
    assert PRIMITIVE_FALLBACK in perception.objects[1].flags
    assert perception.objects[1].carved is not None  # the learned shape is kept


def test_a_scene_without_learned_shapes_is_left_as_it_was():
    calls = []
    first = perceived(learned=(False, False, False))
    assemble = fake_assemble({1}, calls)
    original = assemble(first)
    result, defaults_run = fallback(calls, first, original[1:], assemble, BuildConfig())
    assert calls == [set()] and not result[3].passed and result[1:] == original[1:]


def test_a_scene_that_stands_only_with_our_options_reverts_what_moves_under_the_defaults():
    calls = []
    first = perceived()
    assemble = fake_assemble(set(), calls)

    def under_defaults(xml_path):  # object 0 tips under MuJoCo's defaults while learned
        return report(set() if 0 in calls[-1] else {"object_00"})

    result, defaults_run = fallback(calls, first, assemble(first)[1:], assemble,
                                    BuildConfig(), under_defaults)
    assert calls == [set(), {0}] and result[4]["carving_fallback"] == ["object_00"]
    assert defaults_run.passed  # the kept scene's own run under the defaults, for scene.json


def test_the_learned_scene_is_kept_and_rewritten_when_no_revert_helps():
    calls = []
    first = perceived()
    assemble = fake_assemble(set(), calls)

    def under_defaults(xml_path):  # something tips under the defaults whatever is carved
        return report({"object_01"})

    restored = []
    result, defaults_run = fallback(calls, first, assemble(first)[1:], assemble,
                                    BuildConfig(), under_defaults, restored=restored)
    assert not defaults_run.passed  # the learned scene's run under the defaults
    # tried object 1, then all three; kept the learned scene, its files put back last
    assert calls == [set(), {1}, {0, 1, 2}] and restored == [set()]
    assert "carving_fallback" not in result[4]
    assert all(o.carved is not None for o in result[0].objects)


def test_a_scene_that_stands_beats_one_that_fails_even_with_an_object_pushed():
    # Learned, object 1 falls; carved, it stands but overlap resolution pushed it 5 cm from
    # its photographed pose. Standing is kept (a pushed object is named, a fall is a failure).
    calls = []

    def assemble(perceived):
        carved = {i for i, o in enumerate(perceived.objects) if o.box.center[0] >= 100}
        calls.append(carved)
        moved = set() if 1 in carved else {"object_01"}
        objects = placed(perceived, {1} & carved)
        return perceived, "scene.xml", objects, report(moved), {"repaired": False}

    first = perceived()
    restored = []
    result, _ = fallback(calls, first, assemble(first)[1:], assemble, BuildConfig(),
                         restored=restored)
    assert result[3].passed and result[4]["carving_fallback"] == ["object_01"]
    assert calls == [set(), {1}, {0, 1, 2}] and restored == [{1}]  # the kept files put back


def test_a_rebuild_makes_only_the_reverted_objects_geometry_again(tmp_path, monkeypatch):
    # The bundled example's learned object_01 stands only with our physics options, so its
    # scene is rebuilt once with object_01 carved; the other four keep their geometry.
    import collections
    from pathlib import Path

    import real2sim.geometry.object as object_geometry
    from real2sim.pipeline import build_scene

    made = collections.Counter()
    real_build = object_geometry.build_visual_mesh

    def counting(grid, cfg, name="object"):
        made[name] += 1
        return real_build(grid, cfg, name)

    monkeypatch.setattr(object_geometry, "build_visual_mesh", counting)
    monkeypatch.setenv("REAL2SIM_CACHE_DIR", str(tmp_path / "cache"))
    example = Path(__file__).resolve().parents[1] / "assets" / "examples" / "tabletop"
    result = build_scene(example / "color.png", example / "depth.png", tmp_path / "scene",
                         BuildConfig())
    reverted = result.scene["validation"].get("carving_fallback", [])
    assert reverted, "the example no longer needs the fallback: pick another scene"
    assert all(made[name] == 2 for name in reverted)
    assert all(count == 1 for name, count in made.items() if name not in reverted)

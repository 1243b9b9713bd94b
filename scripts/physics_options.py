"""Measure the physics options for resting contact on built scenes (docs/results.md).

    .venv/bin/python scripts/physics_options.py SCENE.xml|FOLDER ... [--seconds 2]
    .venv/bin/python scripts/physics_options.py --exact DATA --layout clutter --limit 10

Loads each scene.xml (folders are searched for scene.xml files), overrides the solver options
of every variant below on the loaded model and runs the settle check of sim/stability.py
(the same stepping, drift and warning rules). Prints per variant: scenes passing, the worst
translation and rotation of any object, and the mean of each scene's worst rotation. --exact writes scenes of the ground-truth shapes
of a synthetic data set instead (each object's exact mesh, its convex hull as collision
geometry, at its true resting pose; overlap resolution as in a build) into build/exact/.
"""
from __future__ import annotations

import argparse
import statistics
from pathlib import Path

import mujoco
import numpy as np

VARIANTS = {  # name -> (cone, impratio, integrator)
    "ours: elliptic, impratio 10, implicitfast": ("elliptic", 10.0, "implicitfast"),
    "elliptic, impratio 1, implicitfast": ("elliptic", 1.0, "implicitfast"),
    "pyramidal, impratio 1, implicitfast": ("pyramidal", 1.0, "implicitfast"),
    "elliptic, impratio 10, Euler": ("elliptic", 10.0, "euler"),
    "MuJoCo defaults: pyramidal, impratio 1, Euler": ("pyramidal", 1.0, "euler"),
}
CONES = {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC, "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL}
INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER,
               "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}


def settle(xml: Path, cone: str, impratio: float, integrator: str, seconds: float):
    """(passed, worst translation m, worst rotation deg) of one scene under one variant."""
    from real2sim.sim.quaternions import quat_angle_deg
    from real2sim.sim.stability import _free_bodies, _warning_names

    model = mujoco.MjModel.from_xml_path(str(xml))
    model.opt.cone, model.opt.impratio = CONES[cone], impratio
    model.opt.integrator = INTEGRATORS[integrator]
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    bodies = _free_bodies(model)
    start = {name: data.qpos[adr:adr + 7].copy() for name, adr in bodies}
    failed = False
    for _ in range(int(round(seconds / model.opt.timestep))):
        mujoco.mj_step(model, data)
        if _warning_names(data) or not np.all(np.isfinite(data.qpos)):
            failed = True
            break
    moved = [float(np.linalg.norm(data.qpos[adr:adr + 3] - start[n][:3])) for n, adr in bodies]
    turned = [quat_angle_deg(start[n][3:], data.qpos[adr + 3:adr + 7]) for n, adr in bodies]
    worst_m, worst_deg = max(moved, default=0.0), max(turned, default=0.0)
    return (not failed and worst_m < 0.01 and worst_deg < 5.0), worst_m, worst_deg


def write_exact_scenes(data: Path, layout: str, limit: int, out: Path) -> list[Path]:
    """scene.xml of the first `limit` scenes of `layout` built from their exact shapes."""
    from real2sim.config import SceneConfig
    from real2sim.geometry.mass import compute_mass_properties
    from real2sim.sim.scene import SceneObject
    from real2sim.sim.write import place_and_write_scene
    from real2sim.synth.dataset import load_dataset
    from real2sim.types import CameraIntrinsics, ObjectGeometry, TablePlane

    dataset, paths = load_dataset(data), []
    camera = CameraIntrinsics(300.0, 300.0, 159.5, 119.5, 320, 240)
    table_from_cam = np.diag([1.0, -1.0, -1.0, 1.0])
    table_from_cam[2, 3] = 0.8
    table = TablePlane(table_from_cam, (-0.4, 0.4, -0.4, 0.4), np.array([0, 0, -1.0, 0.8]), 1)
    for i in range(len(dataset)):
        scene = dataset.load_scene(i)
        if scene.layout != layout or len(paths) >= limit:
            continue
        objects = [SceneObject(f"object_{k:02d}", np.asarray(o.world_from_object, float),
                               ObjectGeometry(o.mesh, [o.mesh.convex_hull],
                                              compute_mass_properties(o.mesh, 500.0)),
                               (0.5, 0.5, 0.5, 1.0)) for k, o in enumerate(scene.objects)]
        paths.append(place_and_write_scene(table, objects, camera, table_from_cam,
                                           SceneConfig(), out / scene.scene_id)[0])
    return paths


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("paths", nargs="*", type=Path)
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--exact", type=Path, default=None, help="a synthetic data set")
    parser.add_argument("--layout", default="clutter")
    parser.add_argument("--limit", type=int, default=10)
    args = parser.parse_args()
    scenes = sorted(p for path in args.paths
                    for p in ([path] if path.is_file() else path.rglob("scene.xml")))
    if args.exact is not None:
        root = Path(__file__).resolve().parents[1] / "build" / "exact" / args.layout
        scenes += write_exact_scenes(args.exact, args.layout, args.limit, root)
    print(f"{len(scenes)} scenes, {args.seconds:g} s each\n")
    print("| variant | pass | worst drift mm | worst turn deg | mean worst turn deg |")
    print("|---|---|---|---|---|")
    for name, (cone, impratio, integrator) in VARIANTS.items():
        results = [settle(xml, cone, impratio, integrator, args.seconds) for xml in scenes]
        print(f"| {name} | {sum(r[0] for r in results)}/{len(results)} | "
              f"{1000 * max(r[1] for r in results):.1f} | {max(r[2] for r in results):.1f} | "
              f"{statistics.mean(r[2] for r in results):.2f} |", flush=True)


if __name__ == "__main__":
    main()

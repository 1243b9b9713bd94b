"""The content of scene.json: what a person (or a regression test) reads about a build.

Deterministic: no timings (those go to timings.json), no absolute paths, sorted keys.
"""
from __future__ import annotations

import numpy as np

from real2sim.config import BuildConfig, config_to_dict
from real2sim.types import PerceptionResult, RGBDFrame, StabilityReport

SCENE_JSON_VERSION = 1


def scene_from_table_frame(frame: RGBDFrame, table) -> np.ndarray:
    """(4, 4) scene_from_table: from the table frame perception works in to the scene frame the
    MJCF is written in (the user's --extrinsics frame when given, else the table frame itself:
    identity)."""
    if frame.scene_from_cam is None:
        return np.eye(4)
    return frame.scene_from_cam @ np.linalg.inv(table.table_from_cam)


def object_names(count: int) -> list[str]:
    """MJCF body names in scene order: object_00, object_01, ..."""
    return [f"object_{i:02d}" for i in range(count)]


def collision_record(geometry) -> dict:
    """scene.json "collision": what was written ("mesh" or the primitive's kind) and the fit
    of the best primitive tried (kind, RMS distance of the mesh surface and median and 90th
    percentile distance of the observed points to it, m, relative volume error)."""
    fit = geometry.primitive_fit
    record = {"type": geometry.primitive.kind if geometry.primitive else "mesh"}
    if fit is not None:
        record["fit"] = {"kind": fit.kind, "rms_m": fit.rms_m,
                         "observed_median_m": fit.observed_median_m,
                         "observed_p90_m": fit.observed_p90_m,
                         "volume_error": fit.volume_error, "accepted": bool(fit.accepted)}
    return record


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version
    out = {}
    for pkg in ("real2sim", "mujoco", "coacd", "trimesh", "open3d", "scikit-image", "torch"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def displacement_from_photo(table_from_box: np.ndarray, table_from_body: np.ndarray) -> dict:
    """{"translation_m", "rotation_deg"} between the photographed box pose and the written
    body pose (both (4, 4), table frame): overlap resolution plus any repair."""
    from real2sim.sim.quaternions import quat_angle_deg, quat_from_matrix
    return {"translation_m": float(np.linalg.norm(table_from_body[:3, 3] - table_from_box[:3, 3])),
            "rotation_deg": quat_angle_deg(quat_from_matrix(table_from_box[:3, :3]),
                                           quat_from_matrix(table_from_body[:3, :3]))}


def object_entry(obj, est, pose_scene: np.ndarray, stability: StabilityReport,
                 backend: str) -> dict:
    """One object's scene.json record; pose_scene is scene_from_body."""
    from real2sim.sim.quaternions import quat_from_matrix  # mujoco: only when a scene is built

    entry = {
        "name": obj.name,
        "position": pose_scene[:3, 3].tolist(),
        "quaternion_wxyz": quat_from_matrix(pose_scene[:3, :3]).tolist(),
        "box_extents": np.asarray(est.box.extents).tolist(),
        "volume_m3": obj.geometry.mass.volume_m3,
        "mass_kg": obj.geometry.mass.mass,
        "observed_points": int(len(est.points_table)),
        "convex_parts": 0 if obj.geometry.primitive else len(obj.geometry.collision_parts),
        "collision": collision_record(obj.geometry),
        "mean_color": np.asarray(est.mean_color).tolist(),
        "flags": list(obj.flags),
        "support": list(obj.support),
        "touching": list(obj.touching),
        "footprint_base": obj.base_part is not None,
        "support_pads": len(obj.pads),
        "repair": dict(zip(("translation_m", "rotation_deg"),
                           (float(v) for v in obj.repair_table))),
        "displacement_from_photo": displacement_from_photo(est.box.table_from_box(),
                                                           obj.table_from_body),
        "backend": backend,
        "stability": {
            "translation_m": stability.translation_m.get(obj.name),
            "rotation_deg": stability.rotation_deg.get(obj.name),
        },
    }
    if est.latent is not None:
        entry["latent"] = np.asarray(est.latent, dtype=float).tolist()
    return entry


def background_records(perception: PerceptionResult) -> dict:
    """What perception kept out of the bodies: excluded clusters (and why,
    perception/support.py) and the static parts written as `static_*` geoms."""
    return {
        "excluded": [{"reason": e.reason, "pixels": e.pixel_count,
                      "center_table": np.asarray(e.center_table).tolist(),
                      "extent_table": np.asarray(e.extent_table).tolist()}
                     for e in perception.excluded],
        "static_parts": [{"name": p.name, "reason": p.reason, "convex_parts": len(p.hulls_table)}
                         for p in perception.statics],
    }


def validation_record(stability: StabilityReport, checks: dict | None) -> dict:
    return {
        "passed": bool(stability.passed),
        "seconds": stability.seconds,
        "max_translation_m": max(stability.translation_m.values(), default=0.0),
        "max_rotation_deg": max(stability.rotation_deg.values(), default=0.0),
        "max_penetration_m": stability.max_penetration_m,
        "warnings": list(stability.warnings),
        "has_nan": bool(stability.has_nan),
        **(checks or {}),
    }


def scene_summary(frame: RGBDFrame, perception: PerceptionResult, objects: list,
                  stability: StabilityReport, fidelity: dict, cfg: BuildConfig,
                  checks: dict | None = None) -> dict:
    """scene.json as a dict. Poses are in the scene frame (the MJCF world: the table frame, or
    the --extrinsics frame when given); "world_from_camera" is scene_from_cam, named as in the
    --extrinsics file; "extent_table_frame" is TablePlane.extent_table. checks: the repair and
    push-test results ({"repaired", "repair_failed", "moved", "push"}), merged into
    "validation"."""
    from real2sim.sim.support import support_order

    table = perception.table
    scene_from_table = scene_from_table_frame(frame, table)
    k = frame.intrinsics
    entries = [object_entry(obj, est, scene_from_table @ obj.table_from_body, stability,
                            cfg.backend)
               for obj, est in zip(objects, perception.objects)]
    return {
        "format": "real2sim-scene",
        "version": SCENE_JSON_VERSION,
        "intrinsics": {"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy,
                       "width": k.width, "height": k.height},
        "input_downsample_factor": frame.downsample_factor,
        "world_from_camera": (scene_from_table @ table.table_from_cam).tolist(),
        "table": {
            "plane_cam": np.asarray(table.plane_cam).tolist(),
            "extent_table_frame": list(table.extent_table),
            "inlier_count": int(table.inlier_count),
            # median and 90th percentile of the inliers' distance to the plane: the depth noise
            # the primitive fits are allowed (collision.noise_scale)
            "depth_noise_m": [round(float(v), 6) for v in table.noise_m],
            "scene_from_table": scene_from_table.tolist(),
        },
        "objects": entries,
        "support_order": support_order(objects),  # bottom-up along the support graph
        **background_records(perception),
        "validation": validation_record(stability, checks),
        "fidelity": fidelity,
        "versions": _versions(),
        "config": config_to_dict(cfg),
    }

"""Drop objects onto a table in MuJoCo so every ground-truth pose is a real resting pose.

Objects spawn above the table (stacked above earlier ones where they overlap in xy, so
contacts and occlusions happen), fall, and are simulated until every body is at rest (early
stop) or max_settle_s passes. Collision uses the convex hull of each mesh (MuJoCo's own
behaviour for mesh geoms), which is enough for plausible resting poses; objects that leave
the table are discarded and, when too few remain, the whole drop is retried.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from real2sim.errors import SimulationError
from real2sim.synth.config import SynthConfig
from real2sim.synth.shapes import Shape

_FELL_BELOW_M = -0.02  # a body whose origin is this far below the table top has fallen off


@dataclass
class DropResult:
    """kept: indices into the input shapes that rest on the table, in input order;
    world_from_object: (len(kept), 4, 4) their resting poses; settle_s: simulated time of the
    successful attempt; at_rest: whether the rest criterion was met before max_settle_s."""

    kept: list[int]
    world_from_object: np.ndarray
    settle_s: float
    at_rest: bool
    attempts: int


def drop_objects(shapes: list[Shape], rng: np.random.Generator, cfg: SynthConfig) -> DropResult:
    """Spawn `shapes` above the table, drop them, return the resting poses of those kept."""
    want = min(cfg.min_objects, len(shapes))
    best = None
    for attempt in range(1, cfg.redrop_attempts + 2):
        start = spawn_poses(shapes, rng, cfg)
        poses, settle_s, at_rest = simulate_poses(shapes, start, cfg, cfg.max_settle_s,
                                                  stop_at_rest=True)
        kept = [i for i, p in enumerate(poses) if _is_on_table(p, cfg)]
        result = DropResult(kept, poses[kept], settle_s, at_rest, attempt)
        if len(kept) >= want:
            return result
        if best is None or len(kept) > len(best.kept):
            best = result
    if best is None or not best.kept:
        raise SimulationError(f"synth drop: every object fell off the table in "
                              f"{cfg.redrop_attempts + 1} attempts; enlarge table_size_m or "
                              "shrink spawn_half_extent_m")
    return best


def spawn_poses(shapes: list[Shape], rng: np.random.Generator, cfg: SynthConfig) -> np.ndarray:
    """(N, 4, 4) world_from_object start poses: random orientation, random xy in the spawn
    area, z high enough to clear the table and every earlier object overlapping in xy."""
    poses = np.tile(np.eye(4), (len(shapes), 1, 1))
    radii = [float(np.linalg.norm(s.mesh.vertices, axis=1).max()) for s in shapes]
    tops: list[tuple[np.ndarray, float, float]] = []  # (xy, radius, top z)
    hx, hy = cfg.spawn_half_extent_m
    for i, shape in enumerate(shapes):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        xy = rng.uniform([-hx, -hy], [hx, hy])
        floor_z = 0.0
        for other_xy, other_r, other_top in tops:
            if np.linalg.norm(xy - other_xy) < radii[i] + other_r:
                floor_z = max(floor_z, other_top)
        z = floor_z + cfg.drop_gap_m + radii[i]
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, quat)
        poses[i, :3, :3] = rot.reshape(3, 3)
        poses[i, :3, 3] = [xy[0], xy[1], z]
        tops.append((xy, radii[i], z + radii[i]))
    return poses


def simulate_poses(shapes: list[Shape], world_from_object: np.ndarray, cfg: SynthConfig,
                   seconds: float, stop_at_rest: bool = False
                   ) -> tuple[np.ndarray, float, bool]:
    """Simulate from the given poses; returns ((N, 4, 4) final poses, simulated s, at_rest).

    With stop_at_rest, stops (after min_settle_s) once no body still on the table has moved
    more than rest_translation_m / rest_rotation_rad within the last rest_hold_s.
    """
    model = build_drop_model(shapes, world_from_object, cfg)
    data = mujoco.MjData(model)
    check_every = max(1, int(round(0.02 / cfg.timestep_s)))
    hold_steps = int(round(cfg.rest_hold_s / cfg.timestep_s))
    min_steps = int(round(cfg.min_settle_s / cfg.timestep_s))
    total = int(round(seconds / cfg.timestep_s))
    step, at_rest = 0, False
    anchor, anchor_step = data.qpos.copy(), 0
    while step < total:
        mujoco.mj_step(model, data, nstep=check_every)
        step += check_every
        if not np.all(np.isfinite(data.qpos)):
            raise SimulationError("synth drop: the simulation diverged (NaN); lower timestep_s "
                                  "in the synth config")
        if not _moved_little(anchor, data.qpos, len(shapes), cfg):
            anchor, anchor_step = data.qpos.copy(), step
        at_rest = step - anchor_step >= hold_steps
        if stop_at_rest and step >= min_steps and at_rest:
            break
    return _read_poses(data, len(shapes)), step * cfg.timestep_s, at_rest


def build_drop_model(shapes: list[Shape], world_from_object: np.ndarray,
                     cfg: SynthConfig) -> mujoco.MjModel:
    """A MuJoCo model: static table box (top at z = 0) and one free body per shape."""
    spec = mujoco.MjSpec()
    spec.modelname = "synth_drop"
    spec.option.timestep = cfg.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    sx, sy, thickness = cfg.table_size_m
    table = spec.worldbody.add_geom()
    table.name = "table"
    table.type = mujoco.mjtGeom.mjGEOM_BOX
    table.size = [sx / 2, sy / 2, thickness / 2]
    table.pos = [0.0, 0.0, -thickness / 2]
    table.friction = [cfg.friction, 0.005, 0.0005]
    for i, (shape, pose) in enumerate(zip(shapes, world_from_object)):
        name = f"object_{i:02d}"
        mesh = spec.add_mesh()
        mesh.name = name
        # the hull is all MuJoCo collides with; passing only its vertices keeps compile fast
        mesh.uservert = shape.mesh.convex_hull.vertices.astype(np.float64).ravel().tolist()
        body = spec.worldbody.add_body()
        body.name = name
        body.pos = pose[:3, 3].tolist()
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(pose[:3, :3]).ravel())
        body.quat = quat.tolist()
        body.add_freejoint()
        geom = body.add_geom()
        geom.name = f"{name}_collision"
        geom.type = mujoco.mjtGeom.mjGEOM_MESH
        geom.meshname = name
        geom.density = cfg.density_kg_m3
        geom.friction = [cfg.friction, 0.005, 0.0005]
        geom.condim = 6  # rolling friction stops faceted balls creeping forever
    try:
        return spec.compile()
    except Exception as exc:  # MuJoCo raises ValueError with its compiler message
        raise SimulationError(f"synth drop: MuJoCo could not compile the scene ({exc})") \
            from None


def _moved_little(qpos_before: np.ndarray, qpos_now: np.ndarray, n_bodies: int,
                  cfg: SynthConfig) -> bool:
    before, now = qpos_before.reshape(n_bodies, 7), qpos_now.reshape(n_bodies, 7)
    on_table = now[:, 2] > _FELL_BELOW_M  # bodies falling off never rest; ignore them
    shift = np.linalg.norm(now[on_table, :3] - before[on_table, :3], axis=1)
    dots = np.abs(np.sum(now[on_table, 3:] * before[on_table, 3:], axis=1))
    turn = 2.0 * np.arccos(np.clip(dots / (np.linalg.norm(now[on_table, 3:], axis=1)
                                          * np.linalg.norm(before[on_table, 3:], axis=1)),
                                   0.0, 1.0))
    return bool(np.all(shift < cfg.rest_translation_m) and np.all(turn < cfg.rest_rotation_rad))


def _read_poses(data: mujoco.MjData, n_bodies: int) -> np.ndarray:
    qpos = data.qpos.reshape(n_bodies, 7)  # (N, xyz + quat wxyz)
    poses = np.tile(np.eye(4), (n_bodies, 1, 1))
    for i in range(n_bodies):
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, qpos[i, 3:] / np.linalg.norm(qpos[i, 3:]))
        poses[i, :3, :3] = rot.reshape(3, 3)
        poses[i, :3, 3] = qpos[i, :3]
    return poses


def _is_on_table(world_from_object: np.ndarray, cfg: SynthConfig) -> bool:
    x, y, z = world_from_object[:3, 3]
    sx, sy, _ = cfg.table_size_m
    return bool(z > 0.0 and abs(x) < sx / 2 and abs(y) < sy / 2)

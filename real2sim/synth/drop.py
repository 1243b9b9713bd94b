"""Drop objects onto a table in MuJoCo so every ground-truth pose is a real resting pose.

Objects spawn above the table (stacked above earlier ones where they overlap in xy, so
contacts and occlusions happen), fall, and are simulated until every body is at rest (early
stop) or max_settle_s passes. Collision uses the convex hull of each mesh (MuJoCo's own
behaviour for mesh geoms), which is enough for plausible resting poses; objects that leave
the table are discarded and, when too few remain, the whole drop is retried.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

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
    support: list = field(default_factory=list)  # per kept object: "table" | "bin" | kept index
    max_penetration_m: float = 0.0  # deepest contact at rest (hulls), metres


def drop_objects(shapes: list[Shape], rng: np.random.Generator, cfg: SynthConfig,
                 spawn: Callable[[np.random.Generator], np.ndarray] | None = None,
                 statics: Sequence = (), keep: Callable[[np.ndarray], bool] | None = None,
                 min_kept: int | None = None) -> DropResult:
    """Spawn `shapes` above the table (spawn(rng), default spawn_poses), drop them among the
    static boxes `statics` (layouts.StaticPart with collides), return the resting poses of
    those kept (keep(pose), default on the table top)."""
    want = min(cfg.min_objects if min_kept is None else min_kept, len(shapes))
    spawn = spawn or (lambda r: spawn_poses(shapes, r, cfg))
    keep = keep or (lambda pose: _is_on_table(pose, cfg))
    best = None
    for attempt in range(1, cfg.redrop_attempts + 2):
        model = build_drop_model(shapes, spawn(rng), cfg, statics)
        data = mujoco.MjData(model)
        settle_s, at_rest = settle(model, data, len(shapes), cfg, cfg.max_settle_s, True)
        poses = _read_poses(data, len(shapes))
        kept = [i for i, p in enumerate(poses) if keep(p)]
        support, penetration = contact_supports(model, data, kept)
        result = DropResult(kept, poses[kept], settle_s, at_rest, attempt, support, penetration)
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
    """(N, 4, 4) world_from_object start poses: random orientation (thin objects flat),
    random xy in the spawn area, z high enough to clear the table and every earlier object
    overlapping in xy."""
    from real2sim.synth.layouts import scatter_poses

    hx, hy = cfg.spawn_half_extent_m
    return scatter_poses(shapes, rng, lambda r, k: r.uniform([-hx, -hy], [hx, hy]),
                         gap_m=cfg.drop_gap_m)


def simulate_poses(shapes: list[Shape], world_from_object: np.ndarray, cfg: SynthConfig,
                   seconds: float, stop_at_rest: bool = False
                   ) -> tuple[np.ndarray, float, bool]:
    """Simulate from the given poses; returns ((N, 4, 4) final poses, simulated s, at_rest).

    With stop_at_rest, stops (after min_settle_s) once no body still on the table has moved
    more than rest_translation_m / rest_rotation_rad within the last rest_hold_s.
    """
    model = build_drop_model(shapes, world_from_object, cfg)
    data = mujoco.MjData(model)
    elapsed_s, at_rest = settle(model, data, len(shapes), cfg, seconds, stop_at_rest)
    return _read_poses(data, len(shapes)), elapsed_s, at_rest


def settle(model: mujoco.MjModel, data: mujoco.MjData, n_bodies: int, cfg: SynthConfig,
           seconds: float, stop_at_rest: bool) -> tuple[float, bool]:
    """Step data in place; returns (simulated seconds, at_rest) as simulate_poses does."""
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
        if not _moved_little(anchor, data.qpos, n_bodies, cfg):
            anchor, anchor_step = data.qpos.copy(), step
        at_rest = step - anchor_step >= hold_steps
        if stop_at_rest and step >= min_steps and at_rest:
            break
    return step * cfg.timestep_s, at_rest


def contact_supports(model: mujoco.MjModel, data: mujoco.MjData,
                     kept: list[int]) -> tuple[list, float]:
    """What each kept body rests on: the table, the bin or the kept object pushing it up the
    most (summed vertical contact force), and the deepest contact penetration in metres."""
    mujoco.mj_forward(model, data)
    up = np.zeros((model.nbody, model.nbody))  # up[i, j]: upward force of body j on body i
    force = np.zeros(6)
    deepest = 0.0
    for c in range(data.ncon):
        contact = data.contact[c]
        deepest = max(deepest, -float(contact.dist))
        mujoco.mj_contactForce(model, data, c, force)
        normal_z = float(contact.frame[2]) * force[0]  # on geom2, along the normal 1 -> 2
        b1, b2 = model.geom_bodyid[contact.geom1], model.geom_bodyid[contact.geom2]
        up[b2, b1] += normal_z
        up[b1, b2] -= normal_z
    body_of = {i: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"object_{i:02d}")
               for i in kept}
    index_of = {body: k for k, body in enumerate(body_of.values())}
    support = []
    for i in kept:
        pushes = up[body_of[i]]
        best = int(np.argmax(pushes))
        if best in index_of and pushes[best] > 0:
            support.append(index_of[best])
        else:
            world_geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == 0]
            on_bin = any(_touches(data, body_of[i], g, model) for g in world_geoms
                         if model.geom(g).name.startswith("bin"))
            support.append("bin" if on_bin else "table")
    return support, deepest


def _touches(data: mujoco.MjData, body: int, geom: int, model: mujoco.MjModel) -> bool:
    return any((c.geom1 == geom and model.geom_bodyid[c.geom2] == body) or
               (c.geom2 == geom and model.geom_bodyid[c.geom1] == body)
               for c in data.contact[:data.ncon])


def build_drop_model(shapes: list[Shape], world_from_object: np.ndarray, cfg: SynthConfig,
                     statics: Sequence = ()) -> mujoco.MjModel:
    """A MuJoCo model: static table box (top at z = 0), the colliding static boxes (bins)
    and one free body per shape."""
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
    for part in statics:
        if part.collides:
            geom = spec.worldbody.add_geom()
            geom.name, geom.type = part.name, mujoco.mjtGeom.mjGEOM_BOX
            geom.size = [v / 2 for v in part.size_m]
            geom.pos = part.table_from_part[:3, 3].tolist()
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, np.ascontiguousarray(part.table_from_part[:3, :3]).ravel())
            geom.quat = quat.tolist()
            geom.friction = [cfg.friction, 0.005, 0.0005]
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

"""A robot in the scene: load any MJCF robot, attach it with MjSpec.attach at a pose in the
table frame, hold it at its keyframe while the scene is stepped, and list what it touches.

Names: everything of the robot gets the prefix ROBOT_PREFIX (`robot/base`, `robot/home`), and
our own names never contain a "/", so nothing clashes. Files: the robot's meshes and textures
are copied under `meshes/robot/` (their path relative to the robot's file), so the scene folder
stays self-contained and relative.

Options: MjSpec.attach keeps the parent's physics options (ours) and drops the robot's; the
dropped values are recorded (`RobotAttachment.dropped_options`) and the robot's spec is given
ours before attaching, so MuJoCo has no conflict to warn about (its warning would also write
MUJOCO_LOG.TXT into the working folder).

Holding the keyframe (RobotHold): every robot joint starts at the keyframe's qpos and is put
back there, with zero velocity, before every step, and its dofs get a large armature
(HOLD_ARMATURE) in the stepped model only; ctrl and act come from the keyframe too.
The robot is held kinematically rather than by its own actuators because the check is about
our objects: a torque-controlled arm (motor actuators, ctrl = 0) would fall, and servo gains
are the robot's business.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from real2sim.errors import ConfigError, InputFileError, SimulationError
from real2sim.sim.quaternions import quat_from_matrix

ROBOT_PREFIX = "robot/"
# Added to the armature of every held robot dof in the stepped (in-memory) model, kg m^2.
# Putting qpos back each step is not enough alone: within a step the contact solver still
# moves the robot's links, and the moving surface drags what rests on them (measured: a cube
# on a held gripper crept 11 mm in 2 s). 1e2-1e3 stops that (0.0 mm); 1e5 and more spoil the
# solver's conditioning (drift again, 1e9 diverges).
HOLD_ARMATURE = 100.0


@dataclass(frozen=True)
class RobotRequest:
    """What `--robot`, `--robot-pose` and `--robot-keyframe` ask for.

    path: the robot's MJCF file.
    pose_table: (x, y, z) metres and yaw degrees of the robot's base frame in the table frame
        (z along the table normal, up); None: default_robot_pose_table.
    keyframe: the robot's keyframe to hold; None: its first keyframe, or its reference pose
        (qpos0) when it has none.
    """

    path: Path
    pose_table: tuple[float, float, float, float] | None = None
    keyframe: str | None = None
    prefix: str = ROBOT_PREFIX


@dataclass
class RobotAttachment:
    """What attach_robot did. pose_table: (x, y, z m, yaw deg) in the table frame;
    scene_from_robot: (4, 4); keyframe: the robot's own name (None: qpos0);
    dropped_options: option name -> {"robot": its value, "scene": the value kept}."""

    file: str
    prefix: str
    pose_table: tuple[float, float, float, float]
    pose_source: str  # "given" or "default"
    scene_from_robot: np.ndarray
    keyframe: str | None
    dropped_options: dict = field(default_factory=dict)

    def hold(self) -> RobotHold:
        return RobotHold(self.prefix, None if self.keyframe is None
                         else self.prefix + self.keyframe)


def parse_robot_pose(text: str) -> tuple[float, float, float, float]:
    """`x,y,z,yaw` (metres, metres, metres, degrees) -> a tuple; ConfigError otherwise."""
    parts = [p.strip() for p in text.split(",")]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        raise ConfigError(f"--robot-pose '{text}': expected x,y,z,yaw (metres and degrees in "
                          "the table frame), e.g. --robot-pose -0.4,0,0,0")
    return values  # type: ignore[return-value]


def load_robot_spec(path: str | Path) -> mujoco.MjSpec:
    """The robot's MjSpec, checked to compile on its own; InputFileError (one line) when the
    file is missing, not MJCF or does not compile. Unnamed top bodies and keyframes get names
    (`root_00`, `key_00`), so the prefix finds every robot body and a keyframe can be held."""
    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"robot file {path} does not exist; pass the path of a robot's "
                             "MJCF .xml (e.g. a MuJoCo Menagerie arm's <name>.xml)")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        spec.compile()
    except ValueError as exc:
        message = " ".join(str(exc).split())
        raise InputFileError(f"robot file {path}: MuJoCo could not compile it ({message}); "
                             "check that it loads on its own, e.g. python -m mujoco.viewer "
                             f"--mjcf={path}") from None
    for k, body in enumerate(spec.worldbody.bodies):
        body.name = body.name or f"root_{k:02d}"
    for k, key in enumerate(spec.keys):
        key.name = key.name or f"key_{k:02d}"
    return spec


def choose_keyframe(spec: mujoco.MjSpec, name: str | None, where: str) -> str | None:
    """The keyframe to hold: `name`, else the robot's first keyframe, else None (qpos0);
    ConfigError listing the robot's keyframes when `name` is not one of them."""
    names = [key.name for key in spec.keys]
    if name is None:
        return names[0] if names else None
    if name not in names:
        listed = ", ".join(names) if names else "none (leave --robot-keyframe out)"
        raise ConfigError(f"--robot-keyframe '{name}': {where} has no such keyframe; its "
                          f"keyframes: {listed}")
    return name


def default_robot_pose_table(extent_table: tuple[float, float, float, float],
                             table_from_cam: np.ndarray,
                             target_table: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, yaw deg) of a robot at the table edge nearest the camera, facing the objects.

    extent_table: (xmin, xmax, ymin, ymax) of the observed table, table frame, metres.
    table_from_cam: (4, 4) camera pose. target_table: (3,) what to face (the objects' centre).
    The edge is the one the camera's foot point (its position dropped onto the table) lies
    beyond, or nearest to when it is above the table; the base sits on that edge (z = 0) at
    the point nearest the target, and its +x axis points at the target.
    """
    xmin, xmax, ymin, ymax = (float(v) for v in extent_table)
    cam_x, cam_y = (float(v) for v in np.asarray(table_from_cam, dtype=float)[:2, 3])
    target_x, target_y = float(target_table[0]), float(target_table[1])
    beyond = [xmin - cam_x, cam_x - xmax, ymin - cam_y, cam_y - ymax]  # > 0: outside that edge
    edge = int(np.argmax(beyond))
    if edge < 2:
        base = (xmin if edge == 0 else xmax, min(max(target_y, ymin), ymax))
    else:
        base = (min(max(target_x, xmin), xmax), ymin if edge == 2 else ymax)
    yaw = math.degrees(math.atan2(target_y - base[1], target_x - base[0]))
    return (base[0], base[1], 0.0, yaw)


def table_from_robot_pose(pose_table: tuple[float, float, float, float]) -> np.ndarray:
    """(4, 4) table_from_robot of (x, y, z m, yaw deg): a turn about the table normal."""
    x, y, z, yaw_deg = pose_table
    yaw = math.radians(yaw_deg)
    pose = np.eye(4)
    pose[:2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
    pose[:3, 3] = [x, y, z]
    return pose


_OPTION_ENUMS = {"integrator": mujoco.mjtIntegrator, "cone": mujoco.mjtCone,
                 "solver": mujoco.mjtSolver, "jacobian": mujoco.mjtJacobian}


def _option_values(option) -> dict:
    """name -> value of every physics option (lists for vectors, enum names for enums)."""
    out = {}
    for name in (n for n in dir(option) if not n.startswith("_")):
        value = getattr(option, name)
        if isinstance(value, np.ndarray):
            out[name] = [float(v) for v in value]
        elif name in _OPTION_ENUMS:
            out[name] = _OPTION_ENUMS[name](value).name
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            out[name] = value
    return out


def align_options(parent: mujoco.MjSpec, child: mujoco.MjSpec) -> dict:
    """Give `child` the parent's physics options. Returns the options the child sets to
    something other than MuJoCo's default and the parent's (what MjSpec.attach would warn
    about and drop): {name: {"robot": child value, "scene": parent value}}."""
    ours, theirs = _option_values(parent.option), _option_values(child.option)
    default = _option_values(mujoco.MjSpec().option)
    dropped = {name: {"robot": theirs[name], "scene": ours[name]} for name in sorted(ours)
               if theirs.get(name, ours[name]) not in (ours[name], default.get(name))}
    for name in (n for n in ours if theirs.get(n) != ours[n]):
        value = getattr(parent.option, name)
        setattr(child.option, name, value.copy() if isinstance(value, np.ndarray) else value)
    return dropped


def _asset_name(robot_root: Path, source: Path, prefix: str) -> str:
    """`robot/<path relative to the robot's folder>`, or `robot/external/<name>` for a file
    outside it."""
    folder = prefix.strip("/") or "robot"
    try:
        return f"{folder}/{source.relative_to(robot_root).as_posix()}"
    except ValueError:
        return f"{folder}/external/{source.name}"


def move_robot_assets(parent: mujoco.MjSpec, robot: mujoco.MjSpec, prefix: str) -> None:
    """Put the bytes of every robot mesh, height field and texture file into spec.assets under
    `robot/...` names, so write_scene copies them beside our meshes. The parent's texturedir
    becomes its meshdir when the robot has texture files (ours has none)."""
    root = Path(robot.modelfiledir or ".").resolve()
    folders = {"mesh": robot.compiler.meshdir, "texture": robot.compiler.texturedir}
    items = [("mesh", m) for m in [*robot.meshes, *robot.hfields] if m.file]
    items += [("texture", t) for t in robot.textures if t.file]
    taken: dict[str, Path] = {}
    for kind, item in items:
        source = (root / (folders[kind] or "") / item.file).resolve()
        name = _asset_name(root, source, prefix)
        if taken.get(name, source) != source:
            raise InputFileError(f"robot files {taken[name]} and {source} would both be "
                                 f"copied to {name}; rename one of them")
        try:
            data = source.read_bytes()
        except OSError as exc:
            raise InputFileError(f"robot asset {source}: cannot read it ({exc.strerror}); "
                                 "keep the robot's meshes next to its MJCF file") from None
        taken[name] = source
        item.file = name
        # Only the parent holds the bytes: MjSpec.attach renames the files of a child's own
        # asset dict (it inserts the prefix before the file name).
        parent.assets[name] = data
    robot.compiler.meshdir = ""
    robot.compiler.texturedir = ""
    if any(kind == "texture" for kind, _ in items):
        parent.compiler.texturedir = parent.compiler.meshdir


def attach_robot(spec: mujoco.MjSpec, request: RobotRequest, scene_from_table: np.ndarray,
                 pose_table: tuple[float, float, float, float],
                 pose_source: str) -> RobotAttachment:
    """Attach the robot of `request` into `spec` (a scene; nothing else of it changes) at
    `pose_table` (x, y, z m, yaw deg, table frame); scene_from_table (4, 4)."""
    robot = load_robot_spec(request.path)
    keyframe = choose_keyframe(robot, request.keyframe, str(request.path))
    if any(b.name.startswith(request.prefix) for b in spec.bodies):
        raise ConfigError(f"the scene already has bodies named {request.prefix}...; a scene "
                          "holds one robot: attach to the scene without it")
    scene_from_robot = np.asarray(scene_from_table, dtype=float) @ table_from_robot_pose(
        pose_table)
    dropped = align_options(spec, robot)
    move_robot_assets(spec, robot, request.prefix)
    frame = spec.worldbody.add_frame(pos=scene_from_robot[:3, 3],
                                     quat=quat_from_matrix(scene_from_robot[:3, :3]))
    try:
        with warnings.catch_warnings():
            # "a child without asset dict": deliberate, its files are in the parent's dict.
            warnings.filterwarnings("ignore", message="Attaching a child without asset dict")
            spec.attach(robot, prefix=request.prefix, frame=frame)
    except ValueError as exc:
        raise InputFileError(f"robot file {request.path}: MuJoCo could not attach it "
                             f"({' '.join(str(exc).split())})") from None
    return RobotAttachment(Path(request.path).name, request.prefix,
                           tuple(float(v) for v in pose_table), pose_source, scene_from_robot,
                           keyframe, dropped)


@dataclass(frozen=True)
class RobotHold:
    """A robot to hold still while a scene is stepped: its bodies are those named with
    `prefix` and their descendants; `keyframe` is the model's (prefixed) keyframe name, or
    None for the robot's qpos0."""

    prefix: str
    keyframe: str | None

    def bind(self, model: mujoco.MjModel) -> BoundHold:
        """The hold on `model`; adds HOLD_ARMATURE to the robot's dofs of this model."""
        robot_bodies: set[int] = set()
        for b in range(1, model.nbody):  # parents come before children in MuJoCo's order
            if model.body(b).name.startswith(self.prefix) or \
                    int(model.body_parentid[b]) in robot_bodies:
                robot_bodies.add(b)
        qpos_index, dof_index = [], []
        sizes = {mujoco.mjtJoint.mjJNT_FREE: (7, 6), mujoco.mjtJoint.mjJNT_BALL: (4, 3)}
        for j in range(model.njnt):
            if int(model.jnt_bodyid[j]) in robot_bodies:
                nq, nv = sizes.get(int(model.jnt_type[j]), (1, 1))
                qpos_index += range(model.jnt_qposadr[j], model.jnt_qposadr[j] + nq)
                dof_index += range(model.jnt_dofadr[j], model.jnt_dofadr[j] + nv)
        if self.keyframe is None:
            qpos, ctrl, act = model.qpos0.copy(), np.zeros(model.nu), np.zeros(model.na)
        else:
            try:
                key = model.key(self.keyframe)
            except KeyError:
                raise SimulationError(f"the scene has no keyframe '{self.keyframe}' to hold "
                                      "the robot at; attach the robot again") from None
            qpos, ctrl, act = key.qpos.copy(), key.ctrl.copy(), key.act.copy()
        names = {model.body(b).name or f"body_{b}" for b in robot_bodies}
        model.dof_armature[dof_index] += HOLD_ARMATURE
        return BoundHold(np.array(qpos_index, dtype=int), np.array(dof_index, dtype=int),
                         qpos[qpos_index], ctrl, act, frozenset(robot_bodies), frozenset(names))


@dataclass(frozen=True)
class BoundHold:
    """RobotHold on one compiled model: qpos/dof indices of the robot's joints, the held
    values, and the robot's body ids and names."""

    qpos_index: np.ndarray
    dof_index: np.ndarray
    qpos: np.ndarray
    ctrl: np.ndarray
    act: np.ndarray
    body_ids: frozenset
    body_names: frozenset

    def apply(self, data: mujoco.MjData) -> None:
        """Put the robot back at its keyframe, at rest (call before every step)."""
        data.qpos[self.qpos_index] = self.qpos
        data.qvel[self.dof_index] = 0.0
        data.ctrl[:] = self.ctrl
        data.act[:] = self.act

    def owns_body(self, body_id: int) -> bool:
        return body_id in self.body_ids

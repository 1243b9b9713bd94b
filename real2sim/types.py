"""Dataclasses that cross stage boundaries. Frames and units are in the names.

Frames (docs/architecture.md, "Frames"); `a_from_b` is a (4, 4) mapping b to a coordinates:
- cam: OpenCV camera frame (x right, y down, z forward).
- table: table top z = 0, z along the table normal towards the camera, origin where the
  optical axis meets the table, x along the camera's x projected on the table. Perception
  computes it (TablePlane.table_from_cam); every field below that is not `*_cam` is in it.
- scene: the frame the MJCF is written in (MuJoCo's world): the user's frame from
  --extrinsics when given (RGBDFrame.scene_from_cam), else the table frame itself.
- box / body: an object's oriented-box frame, origin at the box centre, axes the box's axes;
  the object's body frame in the MJCF.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics (OpenCV convention: x right, y down, z forward), pixels."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def matrix(self) -> np.ndarray:
        """(3, 3) K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def scaled(self, width: int, height: int) -> "CameraIntrinsics":
        """Intrinsics for the same camera at another resolution."""
        sx, sy = width / self.width, height / self.height
        return CameraIntrinsics(self.fx * sx, self.fy * sy, (self.cx + 0.5) * sx - 0.5,
                                (self.cy + 0.5) * sy - 0.5, width, height)


@dataclass
class RGBDFrame:
    """One registered RGB-D image.

    color: (H, W, 3) uint8 RGB.
    depth_m: (H, W) float32 metres, 0 where invalid.
    scene_from_cam: (4, 4) the camera pose in the user's frame, given by --extrinsics, or None
        (then the scene frame is the table frame).
    """

    color: np.ndarray
    depth_m: np.ndarray
    intrinsics: CameraIntrinsics
    scene_from_cam: np.ndarray | None = None
    downsample_factor: int = 1  # >1 when a large input was reduced (documented behaviour)


@dataclass
class TablePlane:
    """The support plane and the table frame it defines.

    table_from_cam: (4, 4) maps camera coordinates to table coordinates; table top is z = 0.
    extent_table: (xmin, xmax, ymin, ymax) of the observed table points, table frame, metres.
    plane_cam: (4,) a, b, c, d with a x + b y + c z + d = 0, camera frame, unit normal
        towards the camera.
    """

    table_from_cam: np.ndarray
    extent_table: tuple[float, float, float, float]
    plane_cam: np.ndarray
    inlier_count: int
    support_mask: np.ndarray | None = None  # (H, W) bool: the connected support region
    # (median, 90th percentile) distance of the support's inlier points to the plane, metres:
    # the depth noise of this camera at the table's range (0, 0 when unknown)
    noise_m: tuple[float, float] = (0.0, 0.0)


@dataclass
class OrientedBox:
    """A box in the table frame: centre (3,) table frame, metres; rotation (3, 3) the rotation
    part of table_from_box (columns: the box axes in the table frame); extents (3,) full edge
    lengths along the box axes, metres."""

    center: np.ndarray
    rotation: np.ndarray
    extents: np.ndarray

    def table_from_box(self) -> np.ndarray:
        """(4, 4) transform from box coordinates to table coordinates."""
        t = np.eye(4)
        t[:3, :3] = self.rotation
        t[:3, 3] = self.center
        return t

    def volume(self) -> float:
        return float(np.prod(self.extents))

    def up_axis(self, min_cos: float) -> int | None:
        """Index of the box axis along the table normal when it is within arccos(min_cos) of
        it (an upright box), else None."""
        rotation = np.asarray(self.rotation, float)
        axis = int(np.argmax(np.abs(rotation[2])))
        return axis if abs(rotation[2, axis]) >= min_cos else None


@dataclass
class OccupancyGrid:
    """Occupancy probabilities on a regular grid in an object's box frame.

    occupancy: (Gx, Gy, Gz) float32 in [0, 1]; > MeshConfig.iso_level means inside.
    origin_box: (3,) box-frame coordinates of the centre of voxel [0, 0, 0], metres.
    voxel_size: edge length of a voxel, metres (isotropic).
    """

    occupancy: np.ndarray
    origin_box: np.ndarray
    voxel_size: float

    def centers_box(self) -> np.ndarray:
        """(Gx*Gy*Gz, 3) voxel centres in the box frame, C order."""
        idx = np.indices(self.occupancy.shape).reshape(3, -1).T
        return self.origin_box + idx * self.voxel_size


@dataclass
class ObjectEstimate:
    """What a perception backend knows about one object.

    points_table: (N, 3) observed points, table frame, metres.  colors: (N, 3) float in [0, 1].
    pixel_indices: (N,) flat indices into the (H, W) input image of those points.
    latent: the learned object latent z_k (dreamup3d backend), else None.
    flags: documented strings, e.g. "cut_by_border", "small", "hull_fallback".
    carved: the geometric (box, grid) a learned completion replaced, kept so that the build
    can fall back to it for an object whose learned shape does not stand; else None.
    hollow_axis: (a point on the axis (3,), the unit axis out of the opening (3,)), table
    frame, of an open container whose inside perception emptied (perception/cavity.py).
    """

    points_table: np.ndarray
    colors: np.ndarray
    pixel_indices: np.ndarray
    box: OrientedBox  # table frame
    grid: OccupancyGrid  # box frame
    latent: np.ndarray | None = None
    flags: list[str] = field(default_factory=list)
    carved: tuple[OrientedBox, OccupancyGrid] | None = None
    hollow_axis: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def mean_color(self) -> np.ndarray:
        return self.colors.mean(axis=0) if len(self.colors) else np.full(3, 0.5)


@dataclass
class ExcludedCluster:
    """A cluster above the support that did not become an object (perception/support.py).

    reason: "outside_support" | "container_wall" | "container_floor" | "held_from_border" |
        "held_above".
    pixel_count: its image pixels.  center_table, extent_table: (3,) centre and size of its
    axis-aligned bounds, table frame, metres.
    """

    reason: str
    pixel_count: int
    center_table: np.ndarray
    extent_table: np.ndarray


@dataclass
class StaticPart:
    """Background that holds objects up (a bin's walls and floor, a wall objects lean on),
    written as static collision geometry (no joint): `static_00`, ...

    reason: the ExcludedCluster reason of the cluster it came from.
    hulls_table: convex parts, each (V, 3) vertices in the table frame, metres: the observed
        surface thickened behind it (perception/support.static_hulls).
    """

    name: str
    reason: str
    hulls_table: list[np.ndarray]


@dataclass
class PerceptionResult:
    """Output of every backend: the table and the objects in a deterministic order
    (sorted by box centre x, then y, in the table frame, rounded to mm)."""

    table: TablePlane
    objects: list[ObjectEstimate]
    labels: np.ndarray  # (H, W) int32; 0 background/table, k+1 for objects[k], -1 invalid depth
    timings_s: dict[str, float] = field(default_factory=dict)
    excluded: list[ExcludedCluster] = field(default_factory=list)  # clusters not made objects
    statics: list[StaticPart] = field(default_factory=list)  # background holding objects up


@dataclass
class MassProperties:
    """mass kg; com (3,) body frame metres; inertia (3, 3) about the com in the body frame."""

    mass: float
    volume_m3: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass
class CollisionPrimitive:
    """A MuJoCo primitive fitted to an object's mesh (geometry/primitives.py), body frame.

    kind: "box" | "cylinder" | "sphere" | "capsule".
    size: (3,) MuJoCo geom size, metres: box half extents; cylinder/capsule radius and half
        length of the axis (capsule: of its cylinder part); sphere radius (unused entries 0).
    pos_body: (3,) geom centre, body frame, metres.
    rotation_body: (3, 3) geom axes in the body frame (cylinder/capsule axis: third column).
    rms_m: RMS distance of the mesh surface to the primitive surface, metres.
    observed_median_m / observed_p90_m: median and 90th percentile distance of the observed
        points to it, metres.
    volume_error: |primitive volume - mesh volume| / mesh volume.
    accepted: within CollisionConfig's tolerances.
    """

    kind: str
    size: np.ndarray
    pos_body: np.ndarray
    rotation_body: np.ndarray
    rms_m: float
    volume_error: float
    accepted: bool
    observed_median_m: float = 0.0
    observed_p90_m: float = 0.0


@dataclass
class ObjectGeometry:
    """Meshes of one object in its body (box) frame; meshes are trimesh.Trimesh.

    collision_parts: the convex hulls written as collision geoms, or, when `primitive` is the
        collision geometry, one convex mesh of that primitive (for vertex bounds only).
    primitive: the primitive written instead of the hulls, or None.
    primitive_fit: the best primitive tried (accepted or not), for scene.json; None with
        --collision mesh.
    mass: from the collision geometry actually written (primitive, or the union of hulls).
    """

    visual: object
    collision_parts: list
    mass: MassProperties
    flags: list[str] = field(default_factory=list)
    primitive: CollisionPrimitive | None = None
    primitive_fit: CollisionPrimitive | None = None


@dataclass
class StabilityReport:
    """Result of stepping a scene: per-body drift and the verdict. Poses are in the scene
    frame (the MJCF world the scene was written in)."""

    passed: bool
    seconds: float
    translation_m: dict[str, float]
    rotation_deg: dict[str, float]
    max_penetration_m: float
    warnings: list[str]
    has_nan: bool
    # name -> (pos xyz, quat wxyz) in the scene frame
    settled_poses: dict[str, tuple[list[float], list[float]]]

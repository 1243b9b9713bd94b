"""The dreamup3d perception backend: RGBDFrame -> PerceptionResult with the learned model.

Full mode: table plane (perception.plane), N sampled points -> DreamUp3D -> IC-SBP masks,
shape-completion box refit, object-GRAF occupancy grids and latents z_k. Shape-only mode: the
geometric backend's segmentation and poses, with only the learned completion (object-GRAF
occupancy in each given box). Objects follow the geometric backend's order and flags.
"""
from __future__ import annotations

import time

import numpy as np
import torch
from scipy.spatial import cKDTree

from real2sim.config import MeshConfig, ModelConfig, PerceptionConfig
from real2sim.errors import ConfigError, PerceptionError
from real2sim.config import resolve_checkpoint
from real2sim.model.completion_backend import grid_is_usable
from real2sim.model.compose import SlotBoxes
from real2sim.model.config import (DBSCAN_EPS_M, DBSCAN_MIN_POINTS, WORKSPACE_HALF_M,
                                   WORKSPACE_TOP_M)
from real2sim.model.dreamup3d import DreamUp3D, ModelOutput
from real2sim.model.pointcloud import crop_workspace, sample_clean_points
from real2sim.model.weights import load_model
from real2sim.types import ObjectEstimate, OccupancyGrid, OrientedBox, PerceptionResult, RGBDFrame

MIN_SLOT_POINTS = 12  # sampled points a slot needs to count as an object (of N = 2048)
MAX_GRID = 64  # grid cells per box edge at most (bounds inference time)
_MODELS: dict[tuple[str, str, int], tuple[DreamUp3D, int]] = {}


def get_model(cfg: ModelConfig) -> tuple[DreamUp3D, torch.device]:
    """Load (once per process) the checkpoint named by cfg (BuildConfig.model)."""
    if cfg.device not in ("auto", "cpu", "cuda"):
        raise ConfigError(f"model.device '{cfg.device}' is not valid; use auto, cpu, cuda")
    use_cuda = cfg.device == "cuda" or (cfg.device == "auto" and torch.cuda.is_available())
    device = torch.device("cuda" if use_cuda else "cpu")
    path = resolve_checkpoint(cfg.checkpoint)
    # the file's mtime is part of the key: a re-copied checkpoint is reloaded
    key = (str(path), device.type, path.stat().st_mtime_ns if path.is_file() else 0)
    if key not in _MODELS:
        model, step = load_model(path, device)
        _MODELS[key] = (model, step)
    return _MODELS[key][0], device


def make_grid(model: DreamUp3D, out: ModelOutput, slot: int, voxel_m: float
              ) -> OccupancyGrid:
    """Object-GRAF occupancy of `slot` (0-based, batch item 0 of `out`) on a regular grid of
    voxel_m metres (8 to MAX_GRID cells per edge) covering its canonical cube, box frame."""
    size = float(out.object_boxes.size[0, slot])
    g = int(np.clip(np.ceil(size / voxel_m), 8, MAX_GRID))
    voxel = size / g
    c = (torch.arange(g, dtype=torch.float32) + 0.5) / g * 2 - 1
    pts = torch.stack(torch.meshgrid(c, c, c, indexing="ij"), -1).reshape(1, -1, 3)  # (1, g^3, 3)
    planes = out.object_planes[slot:slot + 1]
    with torch.no_grad():
        sigma, _ = model.object_graf.query(planes, pts.to(planes.device))
    phi = torch.tanh(torch.nn.functional.softplus(sigma)).view(g, g, g).cpu().numpy()
    origin = np.full(3, -size / 2 + voxel / 2)
    return OccupancyGrid(occupancy=phi.astype(np.float32), origin_box=origin, voxel_size=voxel)


def prepare_points(frame: RGBDFrame, cfg: PerceptionConfig, table=None):
    """Back-project, fit the table (unless given), crop to the workspace. Returns the
    TablePlane, points_table (N, 3) metres, colours (N, 3) in [0, 1] and pixel_indices (N,)
    flat image indices (DBSCAN filtering happens when sampling the model's points)."""
    from real2sim.perception.backproject import backproject_depth
    from real2sim.perception.plane import fit_support_plane
    from real2sim.transforms import transform_points

    points_cam, colors, pixels = backproject_depth(frame)
    if table is None:
        table = fit_support_plane(points_cam, colors, frame, cfg)
    points_table = transform_points(table.table_from_cam, points_cam)
    keep = crop_workspace(points_table, WORKSPACE_HALF_M, WORKSPACE_TOP_M)
    if keep.sum() < 16:
        raise PerceptionError(f"only {int(keep.sum())} depth points lie in the {WORKSPACE_HALF_M}"
                              " m workspace around the table centre; point the camera at the "
                              "table or use the geometric backend")
    return table, points_table[keep], colors[keep], pixels[keep]


def perceive_dreamup3d(frame: RGBDFrame, model_cfg: ModelConfig, cfg: PerceptionConfig,
                       mesh_cfg: MeshConfig, seed: int = 0, shape_only: bool = False,
                       observed_fraction: float = 1.0) -> PerceptionResult:
    """DreamUp3D perception of one frame (module docstring), with BuildConfig's model,
    perception and mesh sub-configs (the mesh thresholds decide whether a learned grid is
    solid enough) and its seed (point sampling). observed_fraction in (0, 1] keeps that
    share of each object's observed points for the box refit (paper Table III); it has no
    effect with shape_only (the geometric boxes are kept)."""
    from real2sim.perception.geometric import flag_object, sort_key

    if not 0.0 < observed_fraction <= 1.0:
        raise ConfigError(f"observed_fraction={observed_fraction} must lie in (0, 1]")
    t0 = time.perf_counter()
    timings: dict[str, float] = {}
    model, device = get_model(model_cfg)
    n = model.cfg.num_points
    if shape_only:
        return complete_shapes(frame, cfg, mesh_cfg, seed, model, device)
    table, pts, cols, pixels = prepare_points(frame, cfg)
    timings["prepare"] = time.perf_counter() - t0
    rng = np.random.default_rng(seed)
    sample = sample_clean_points(pts, n, DBSCAN_EPS_M, DBSCAN_MIN_POINTS, rng)
    p_t = torch.as_tensor(pts[sample], dtype=torch.float32, device=device).unsqueeze(0)
    c_t = torch.as_tensor(cols[sample], dtype=torch.float32, device=device).unsqueeze(0)
    t1 = time.perf_counter()
    with torch.no_grad():
        out = model(p_t, c_t, observed_fraction=observed_fraction)
    timings["forward"] = time.perf_counter() - t1
    slot_of_sample = out.masks[0].argmax(dim=0).cpu().numpy()  # 0 bg, 1..S, S+1 scope
    s = model.cfg.num_slots
    nearest = cKDTree(pts[sample]).query(pts, k=1)[1]
    slot_of_point = slot_of_sample[nearest]
    objects = []
    for slot in range(s):
        if (slot_of_sample == slot + 1).sum() < MIN_SLOT_POINTS:
            continue
        if int((out.slot_weight[0, slot] > 0.5).sum()) < 4:
            continue  # no confident point: the network kept the seed frame, not an object
        members = np.flatnonzero(slot_of_point == slot + 1)
        box = OrientedBox(center=out.object_boxes.center[0, slot].cpu().numpy().astype(float),
                          rotation=out.object_boxes.rotation[0, slot].cpu().numpy().astype(float),
                          extents=out.object_boxes.extents[0, slot].cpu().numpy().astype(float))
        grid = make_grid(model, out, slot, cfg.completion_voxel_m)
        flags = flag_object(pixels[members], box.extents, frame, cfg)
        if not grid_is_usable(grid, mesh_cfg):
            from real2sim.perception.completion import complete_observed_only
            grid = complete_observed_only(pts[members], box, cfg)
            flags = sorted(set(flags) | {LEARNED_SHAPE_FALLBACK})
        objects.append(ObjectEstimate(points_table=pts[members], colors=cols[members],
                                      pixel_indices=pixels[members], box=box, grid=grid,
                                      latent=out.z_mu[0, slot].cpu().numpy().astype(np.float32),
                                      flags=flags))
    objects.sort(key=sort_key)
    labels = np.where(frame.depth_m.reshape(-1) > 0, 0, -1).astype(np.int32)
    for i, obj in enumerate(objects):
        labels[obj.pixel_indices] = i + 1
    timings["total"] = time.perf_counter() - t0
    return PerceptionResult(table=table, objects=objects,
                            labels=labels.reshape(frame.depth_m.shape), timings_s=timings)


LEARNED_SHAPE_FALLBACK = "learned_shape_fallback"


def complete_shapes(frame: RGBDFrame, cfg: PerceptionConfig, mesh_cfg: MeshConfig, seed: int,
                    model: DreamUp3D, device: torch.device) -> PerceptionResult:
    """Geometric segmentation and boxes; grids and latents from the object-GRAF."""
    from real2sim.perception.geometric import perceive_geometric

    geo = perceive_geometric(frame, cfg, complete=False)
    if not geo.objects:
        return geo
    _, pts, cols, pixels = prepare_points(frame, cfg, table=geo.table)
    rng = np.random.default_rng(seed)
    sample = sample_clean_points(pts, model.cfg.num_points, DBSCAN_EPS_M, DBSCAN_MIN_POINTS, rng)
    label_of_pixel = geo.labels.reshape(-1)
    lab = label_of_pixel[pixels[sample]]  # 0 table, i+1 object i, -1 none
    n_objects = len(geo.objects)
    masks = np.zeros((n_objects + 2, len(sample)), dtype=np.float32)  # (S+2, N), S = n_objects
    masks[0, lab <= 0] = 1.0
    for i in range(n_objects):
        masks[i + 1, lab == i + 1] = 1.0
    boxes = geo_boxes([o.box for o in geo.objects], model, device)
    p_t = torch.as_tensor(pts[sample], dtype=torch.float32, device=device).unsqueeze(0)
    c_t = torch.as_tensor(cols[sample], dtype=torch.float32, device=device).unsqueeze(0)
    with torch.no_grad():
        out = model(p_t, c_t, masks_override=torch.as_tensor(masks, device=device).unsqueeze(0),
                    boxes_override=boxes)
    for slot, obj in enumerate(geo.objects):
        grid = make_grid(model, out, slot, cfg.completion_voxel_m)
        obj.latent = out.z_mu[0, slot].cpu().numpy().astype(np.float32)
        if grid_is_usable(grid, mesh_cfg):
            obj.grid = grid
            obj.flags = sorted(set(obj.flags) | {"learned_completion"})
        else:  # keep the observed-only grid perceive_geometric made
            obj.flags = sorted(set(obj.flags) | {LEARNED_SHAPE_FALLBACK})
    return geo


def geo_boxes(boxes: list[OrientedBox], model: DreamUp3D, device: torch.device) -> SlotBoxes:
    """SlotBoxes (B = 1, S = len(boxes)) from table-frame oriented boxes; cube edge =
    box_margin x largest extent."""
    cfg = model.cfg
    ext = torch.as_tensor(np.stack([b.extents for b in boxes]), dtype=torch.float32)
    size = (ext.max(-1).values * cfg.box_margin).clamp(cfg.min_box_m, 2 * cfg.initial_box_m)
    return SlotBoxes(
        torch.as_tensor(np.stack([b.center for b in boxes]), dtype=torch.float32)[None].to(device),
        torch.as_tensor(np.stack([b.rotation for b in boxes]), dtype=torch.float32)[None].to(device),
        size[None].to(device), ext[None].to(device))

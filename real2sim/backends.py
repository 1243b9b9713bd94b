"""Backend adapters: each maps (RGBDFrame, BuildConfig) -> PerceptionResult.

The pipeline looks these up by name (pipeline.BACKENDS); imports are lazy so the geometric
backend never pays for torch.
"""
from __future__ import annotations

from real2sim.config import BuildConfig
from real2sim.types import PerceptionResult, RGBDFrame


def segmentation_cue(cfg: BuildConfig):
    """None for perception.segmentation = "geometric", else the learned edge cue
    (model/segment_learned.py) of the configured checkpoint."""
    if cfg.perception.segmentation == "geometric":
        return None
    from real2sim.config import resolve_checkpoint
    from real2sim.model.segment_learned import LearnedEdgeCue
    return LearnedEdgeCue(resolve_checkpoint(cfg.perception.segmentation_checkpoint),
                          cfg.perception.segmentation, seed=cfg.seed)


def finished(result: PerceptionResult, cfg: BuildConfig) -> PerceptionResult:
    """The completed result with the inside of its open round containers emptied
    (perception/cavity.py, when perception.hollow_containers is on) and its boxes' tops
    lowered off the top faces' noise (perception/box_top.py); in place."""
    if cfg.perception.hollow_containers:
        from real2sim.perception.cavity import hollow_perception
        hollow_perception(result, cfg.perception.completion_voxel_m,
                          cfg.perception.container_wall_voxels)
    from real2sim.perception.box_top import lower_box_tops
    lower_box_tops(result.objects, cfg.perception.box_top_quantile)
    return result


def carve_scene(frame: RGBDFrame, cfg: BuildConfig) -> PerceptionResult:
    """Segmentation, boxes and the carving of each object, containers still filled (what the
    completion net was trained on)."""
    from real2sim.perception.geometric import perceive_geometric
    return perceive_geometric(frame, cfg.perception, complete=True,
                              edge_keep=segmentation_cue(cfg))


def perceive_geometric_completed(frame: RGBDFrame, cfg: BuildConfig) -> PerceptionResult:
    return finished(carve_scene(frame, cfg), cfg)


def perceive_observed_only(frame: RGBDFrame, cfg: BuildConfig) -> PerceptionResult:
    from real2sim.perception.geometric import perceive_geometric
    return perceive_geometric(frame, cfg.perception, complete=False,
                              edge_keep=segmentation_cue(cfg))


def perceive_dreamup3d_full(frame: RGBDFrame, cfg: BuildConfig) -> PerceptionResult:
    from real2sim.model.backend import perceive_dreamup3d
    return perceive_dreamup3d(frame, cfg.model, cfg.perception, cfg.mesh, seed=cfg.seed)


def perceive_dreamup3d_shape(frame: RGBDFrame, cfg: BuildConfig) -> PerceptionResult:
    from real2sim.model.backend import perceive_dreamup3d
    return perceive_dreamup3d(frame, cfg.model, cfg.perception, cfg.mesh, seed=cfg.seed,
                              shape_only=True)


def perceive_dreamup3d_fraction(frame: RGBDFrame, cfg: BuildConfig,
                                observed_fraction: float) -> PerceptionResult:
    from real2sim.model.backend import perceive_dreamup3d
    return perceive_dreamup3d(frame, cfg.model, cfg.perception, cfg.mesh, seed=cfg.seed,
                              observed_fraction=observed_fraction)


def perceive_dreamup3d_completion(frame: RGBDFrame, cfg: BuildConfig) -> PerceptionResult:
    """The geometric backend's result (its segmentation, boxes, carving), then the learned
    per-object completion and box refit."""
    from real2sim.model.completion_backend import complete_perception
    return finished(complete_perception(carve_scene(frame, cfg), cfg.model, cfg.perception,
                                        cfg.mesh, seed=cfg.seed, frame=frame), cfg)

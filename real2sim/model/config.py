"""Architecture hyper-parameters of the DreamUp3D network.

`DreamUp3DConfig` is stored inside every checkpoint (as JSON) so a checkpoint rebuilds its own
network; `real2sim.config.ModelConfig` (checkpoint path, device) is the build-time setting
that chooses which checkpoint to load. Letters: N points, S object slots, R tri-plane
resolution, C tri-plane channels, G shape-voxel resolution (the paper's S^3 voxels).
"""
from __future__ import annotations

from dataclasses import dataclass

from real2sim.errors import ConfigError


# Input preparation, the same at training (TrainConfig's defaults) and inference
# (model/backend.py): the workspace crop and the DBSCAN noise filter before sampling N points.
WORKSPACE_HALF_M = 0.6  # points kept within |x|, |y| <= this (table frame), metres
WORKSPACE_TOP_M = 0.5  # and -0.05 <= z <= this
DBSCAN_EPS_M = 0.02  # DBSCAN radius of the input noise filter
DBSCAN_MIN_POINTS = 8  # DBSCAN core size; points outside all clusters are dropped


@dataclass(frozen=True)
class DreamUp3DConfig:
    num_points: int = 2048  # N input points per scene; 2048 fits a CPU step in well under 1 s
    num_slots: int = 6  # S object slots; masks are background + S objects + redundant scope
    feature_dim: int = 32  # C of zeta_seg and zeta_feat
    backbone_channels: tuple[int, ...] = (32, 64, 128)  # U-Net width per level (N, N/4, N/16)
    backbone_radii_m: tuple[float, ...] = (0.025, 0.05, 0.1)  # KPConv neighbour radius per level
    neighbours: int = 16  # M neighbours per KPConv query (fixed; radius masks the far ones)
    kernel_points: int = 15  # K kernel points: one centre + K-1 on a sphere
    pool_stride: int = 4  # points kept per level = previous / stride
    object_points: int = 256  # points gathered per slot (highest mask values) for the encoders
    encoder_channels: tuple[int, ...] = (32, 64)  # object/shape/background encoder widths
    encoder_radii: tuple[float, ...] = (0.15, 0.35)  # in canonical units ([-1, 1] box)
    latent_dim: int = 32  # size of e_k, z_k and z_bg
    triplane_res: int = 32  # R
    triplane_channels: int = 16  # C
    decoder_hidden: int = 32  # width of the tri-plane MLP
    shape_voxels: int = 16  # G shape voxels per box edge (the paper's S)
    occupancy_threshold: float = 0.5  # phi_T: voxels with phi > phi_T are completion points
    initial_box_m: float = 0.4  # b of the first canonicalisation; larger than any object
    box_margin: float = 1.15  # refit box edge b = margin x the largest box extent
    min_box_m: float = 0.03  # lower bound on b so tiny masks do not blow up coordinates
    scene_half_extent_m: float = 0.6  # background tri-plane covers |x|,|y| <= this, metres
    background_slab_m: float = 0.01  # background may be occupied only below z = this (table)
    icsbp_temperature: float = 1.0  # distance-kernel scale: alpha = exp(-|dzeta|^2 / temp)
    colour_std: float = 0.1  # sigma_std of the colour likelihood in L_obs (RGB in [0, 1])

    def __post_init__(self) -> None:
        if len(self.backbone_channels) != len(self.backbone_radii_m):
            raise ConfigError("DreamUp3DConfig: backbone_channels and backbone_radii_m need "
                              f"the same length, got {self.backbone_channels} and "
                              f"{self.backbone_radii_m}")
        if len(self.encoder_channels) != len(self.encoder_radii):
            raise ConfigError("DreamUp3DConfig: encoder_channels and encoder_radii need the "
                              f"same length, got {self.encoder_channels}, {self.encoder_radii}")
        if self.num_slots < 1 or self.num_points < 16:
            raise ConfigError(f"DreamUp3DConfig: num_slots={self.num_slots} must be >= 1 and "
                              f"num_points={self.num_points} >= 16")
        if not 0.0 < self.occupancy_threshold < 1.0:
            raise ConfigError(f"DreamUp3DConfig: occupancy_threshold={self.occupancy_threshold}"
                              " must lie in (0, 1)")


def tiny_model_config(**overrides) -> DreamUp3DConfig:
    """Tiny sizes (N=64, R=8, G=4) for unit tests and smoke runs; seconds on one CPU core."""
    values = dict(num_points=64, num_slots=2, feature_dim=8, backbone_channels=(8, 16),
                  backbone_radii_m=(0.05, 0.1), neighbours=8, kernel_points=5,
                  object_points=16, encoder_channels=(8,), encoder_radii=(0.3,), latent_dim=8,
                  triplane_res=8, triplane_channels=4, decoder_hidden=8, shape_voxels=4)
    values.update(overrides)
    return DreamUp3DConfig(**values)

"""CompletionNet's sizes and constants, shared by the torch net (model/completion.py) and its
NumPy inference (model/completion_numpy.py); importing this module does not import torch."""
from __future__ import annotations

import math
from dataclasses import dataclass

from real2sim.errors import ConfigError

# sigma at which phi = tanh(softplus(sigma)) = 0.5: the carving's prior logit is centred here
SIGMA_HALF = math.log(math.exp(math.atanh(0.5)) - 1.0)
INPUT_FEATURES = 6  # RGB, canonical height, carved value at the point, constant 1
INITIAL_LOGVAR = -4.0  # initial log-variance of z_k
BOX_FEATURES = 4  # cube edge (decimetres) and the box extents divided by the cube edge


@dataclass(frozen=True)
class CompletionConfig:
    input_points: int = 512  # N of the object's own observed points per forward
    carve_res: int = 32  # G_c: carved occupancy resampled into the canonical cube
    shape_voxels: int = 16  # G: shape-GRAF voxels per edge for the box refit
    encoder_channels: tuple[int, ...] = (32, 64)  # KPConv point-set encoder widths
    encoder_radii: tuple[float, ...] = (0.15, 0.35)  # neighbour radii, canonical units
    kernel_points: int = 15  # K kernel points of each KPConv
    neighbours: int = 16  # M neighbours per KPConv query
    pool_stride: int = 4  # strided pooling between encoder blocks
    latent_dim: int = 48  # L of e_k and z_k
    triplane_res: int = 32  # R
    triplane_channels: int = 16  # C of the latent's tri-planes
    carve_channels: int = 8  # C of the carving's tri-plane channels
    decoder_hidden: int = 64  # width of the residual MLP
    volume_channels: int = 0  # C_v of the 3D conv over the carving (0 = none, session-2 nets)
    prior_logit: float = 3.0  # carving prior: sigma = SIGMA_HALF + prior_logit * (2c - 1)
    occupancy_threshold: float = 0.5  # phi_T of the box refit
    box_margin: float = 1.15  # cube edge = margin x the box's largest extent
    min_box_m: float = 0.03  # smallest cube edge, metres

    def __post_init__(self) -> None:
        if len(self.encoder_channels) != len(self.encoder_radii):
            raise ConfigError("CompletionConfig: encoder_channels and encoder_radii need the "
                              f"same length, got {self.encoder_channels}, {self.encoder_radii}")
        if self.input_points < 16 or self.carve_res < 4 or self.shape_voxels < 4:
            raise ConfigError(f"CompletionConfig: input_points={self.input_points} (>= 16), "
                              f"carve_res={self.carve_res} and shape_voxels="
                              f"{self.shape_voxels} (>= 4) too small")


def tiny_completion_config(**overrides) -> CompletionConfig:
    """Tiny sizes for unit tests (N=64, R=16, G=8, G_c=8): about 0.1 s per step of 8."""
    values = dict(input_points=64, carve_res=8, shape_voxels=8, encoder_channels=(8, 16),
                  encoder_radii=(0.3, 0.6), kernel_points=5, neighbours=8, latent_dim=8,
                  triplane_res=16, triplane_channels=4, carve_channels=4, decoder_hidden=32)
    values.update(overrides)
    return CompletionConfig(**values)

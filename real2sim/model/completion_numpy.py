"""CompletionNet's inference forward in NumPy: the eval-mode pass of model/completion.py
(shape encoder, shape-GRAF, box refit, object encoder, object-GRAF) without importing torch.

Why: importing torch takes 2.3 s of a 2-core build that needs 11 s in all, and the forward
pass itself is small (0.6 M weights, five objects a build). Training stays in torch; this
module reads the same weights (a .npz written by `real2sim export-completion`, or a training
checkpoint through torch) and tests/model/test_completion_numpy.py holds it to the torch net.
The object grid (48-64^3 queries, most of the time) is sampled separably: on a regular grid
each tri-plane is read at G^2 points and the decoder's first linear layer distributes over
the three planes' features, so no (G^3, C) gather is made.

Nets with the 3D carving branch (volume_channels > 0) run here too: its four 3D convolutions
over the 32^3 carving are small (16^3 output cells), and their features are read on the grid
separably like the planes.
Letters (STYLE.md): B objects, N points, G grid cells per edge, G_c carved cells per edge,
C channels, R tri-plane resolution, L latent size, Q queries.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from real2sim.model.completion_config import SIGMA_HALF, CompletionConfig
from real2sim.model.completion_io import LearnedShape, cube_grid, grid_cells, object_arrays
from real2sim.model.numpy_ops import (F32, border_matrix, conv2d_3x3, conv3d_3x3x3,
                                      gather_points, group_norm, leaky_relu, mlp,
                                      nearest_neighbours, occupancy_from_sigma, resize_bilinear,
                                      sample_matrix, sample_plane, trilinear, trilinear_border)
from real2sim.perception.boxes import fit_min_volume_box
from real2sim.types import ObjectEstimate, OrientedBox

PLANE_AXES = ((0, 1), (0, 2), (1, 2))  # as model/triplane.py: (width, height) axes of a plane
OUTSIDE_SIGMA = -12.0  # ResidualGRAF.OUTSIDE_SIGMA
KP_SIGMA_RATIO = 0.5  # KPConv's sigma_ratio default


@dataclass
class CubeBoxes:
    """B canonical cubes: center (B, 3) table-frame metres, rotation (B, 3, 3) table_from_box,
    extents (B, 3) metres, size (B,) the cube edge mapped to [-1, 1]."""

    center: np.ndarray
    rotation: np.ndarray
    extents: np.ndarray
    size: np.ndarray

    def canonical(self, points_table: np.ndarray) -> np.ndarray:
        """(B, N, 3) table metres -> (B, N, 3) canonical, R^T (p - T) 2 / b."""
        local = np.einsum("bji,bnj->bni", self.rotation, points_table - self.center[:, None])
        return (local * (F32(2.0) / self.size)[:, None, None]).astype(F32)

    def table(self, points_can: np.ndarray) -> np.ndarray:
        """(B, N, 3) canonical -> (B, N, 3) table metres."""
        local = points_can * (self.size / F32(2.0))[:, None, None]
        return (np.einsum("bij,bnj->bni", self.rotation, local)
                + self.center[:, None]).astype(F32)

    def features(self) -> np.ndarray:
        """completion.box_features: (B, 4) cube edge in decimetres, extents / edge."""
        return np.concatenate([self.size[:, None] * F32(10.0),
                               self.extents / self.size[:, None]], -1).astype(F32)


def cube_boxes(center, rotation, extents, cfg: CompletionConfig) -> CubeBoxes:
    """completion.cube_boxes: cube edge = box_margin x the largest extent (>= min_box_m)."""
    center, rotation, extents = (np.asarray(a, F32) for a in (center, rotation, extents))
    size = np.maximum(extents.max(-1) * F32(cfg.box_margin), F32(cfg.min_box_m)).astype(F32)
    return CubeBoxes(center, rotation, extents, size)


def voxel_coords(resolution: int) -> np.ndarray:
    """(G,) cell centres of [-1, 1] as compose.make_voxel_centres computes them (float32)."""
    return (np.arange(resolution, dtype=F32) + F32(0.5)) / F32(resolution) * F32(2) - F32(1)


def voxel_centres(resolution: int) -> np.ndarray:
    """compose.make_voxel_centres: (G^3, 3), x slowest."""
    c = voxel_coords(resolution)
    return np.stack(np.meshgrid(c, c, c, indexing="ij"), -1).reshape(-1, 3)


@dataclass
class NumpyCompletion:
    """The forward pass's results used by inference: the refit boxes, the object-GRAF's
    planes (B, 3, C', R, R), the carving in the refit cubes (B, G_c^3) and z_mu (B, L)."""

    object_boxes: CubeBoxes
    object_planes: np.ndarray
    carved_object: np.ndarray
    z_mu: np.ndarray


class NumpyCompletionNet:
    """CompletionNet in eval mode from its state dict (name -> array)."""

    def __init__(self, cfg: CompletionConfig, state: dict[str, np.ndarray]):
        self.cfg = cfg
        self.state = {k: np.asarray(v, F32) for k, v in state.items()}
        self.iso_level = float(self.state["iso_level"])

    def _layers(self, prefix: str, count: int) -> list[tuple[np.ndarray, np.ndarray]]:
        """make_mlp's Linear layers sit at even Sequential indices (LeakyReLU between)."""
        return [(self.state[f"{prefix}.{2 * i}.weight"], self.state[f"{prefix}.{2 * i}.bias"])
                for i in range(count)]

    def _kpconv(self, prefix: str, query, support, features, radius: float) -> np.ndarray:
        """kpconv.KPConv: query (B, Q, 3), support (B, N, 3), features (B, N, C) -> (B, Q, C')."""
        idx, valid = nearest_neighbours(query, support, self.cfg.neighbours, radius)
        rel = gather_points(support, idx) - query[:, :, None]  # (B, Q, M, 3)
        nb_feat = gather_points(features, idx) * valid[..., None]  # (B, Q, M, C)
        kp = self.state[f"{prefix}.kernel_points"]  # (K, 3)
        sq = (rel * rel).sum(-1, keepdims=True) - F32(2.0) * rel @ kp.T + (kp * kp).sum(-1)
        corr = np.maximum(F32(1.0) - np.sqrt(np.maximum(sq, F32(1e-12)))
                          / F32(radius * KP_SIGMA_RATIO), F32(0.0))  # (B, Q, M, K)
        weighted = np.einsum("bqmk,bqmc->bqkc", corr, nb_feat, optimize=True)  # (B, Q, K, C)
        count = np.maximum(valid.sum(-1, keepdims=True), 1).astype(F32)  # (B, Q, 1)
        b, q = weighted.shape[:2]
        out = weighted.reshape(b, q, -1) @ self.state[f"{prefix}.weight"] / count
        return out + self.state[f"{prefix}.bias"]

    def _encode(self, prefix: str, points, features) -> np.ndarray:
        """encoders.PointSetEncoder: points (B, N, 3), features (B, N, C) -> (B, out)."""
        pts, feat = points, features
        weights = np.ones(points.shape[:2], F32)
        for i, (channels, radius) in enumerate(zip(self.cfg.encoder_channels,
                                                   self.cfg.encoder_radii)):
            stride = 1 if i == 0 else self.cfg.pool_stride
            query = pts[:, ::stride]
            block = f"{prefix}.blocks.{i}"
            feat = self._kpconv(f"{block}.conv", query, pts, feat, radius)
            feat = leaky_relu(group_norm(feat, min(8, channels), self.state[f"{block}.norm.weight"],
                                         self.state[f"{block}.norm.bias"]))
            pts, weights = query, weights[:, ::stride]
        w = weights[..., None]
        mean = (feat * w).sum(1) / np.maximum(w.sum(1), F32(1e-3))
        peak = (feat * w).max(1)
        return mlp(np.concatenate([mean, peak], -1), self._layers(f"{prefix}.head", 2))

    def _inputs(self, boxes: CubeBoxes, points_table, colors, carved) -> tuple:
        """CompletionNet.encode's inputs: canonical points and their 6 features."""
        can = boxes.canonical(points_table)  # (B, N, 3)
        c = np.stack([trilinear(carved[b], can[b]) for b in range(len(can))])  # (B, N)
        ones = np.ones_like(c)
        return can, np.concatenate([colors, can[..., 2:3], c[..., None], ones[..., None]], -1)

    def _planes(self, prefix: str, latent: np.ndarray, carved: np.ndarray) -> np.ndarray:
        """ResidualGRAF.make_planes: latent (B, L'), carved (B, G_c^3) -> (B, 3, C', R, R)."""
        cfg, s = self.cfg, self.state
        r, c = cfg.triplane_res, cfg.triplane_channels
        base = max(2, r // 4)
        x = (latent @ s[f"{prefix}.generator.fc.weight"].T + s[f"{prefix}.generator.fc.bias"])
        x = x.reshape(len(latent), 3 * c, base, base)
        size, stage = base, 0
        while size < r:
            x = resize_bilinear(x, 2 * x.shape[-2], 2 * x.shape[-1])
            x = leaky_relu(conv2d_3x3(x, s[f"{prefix}.generator.stages.{stage}.weight"],
                                      s[f"{prefix}.generator.stages.{stage}.bias"]))
            size, stage = size * 2, stage + 1
        if x.shape[-1] != r:
            x = resize_bilinear(x, r, r)
        x = conv2d_3x3(x, s[f"{prefix}.generator.out.weight"], s[f"{prefix}.generator.out.bias"])
        latent_planes = x.reshape(len(latent), 3, c, r, r)
        g = cfg.carve_res
        vol = carved.reshape(-1, g, g, g)
        carve_planes = []
        for i, (u, v) in enumerate(PLANE_AXES):
            normal = 1 + ({0, 1, 2} - {u, v}).pop()
            proj = np.stack([vol.mean(normal), vol.max(normal)], 1)  # (B, 2, u, v)
            proj = resize_bilinear(proj.transpose(0, 1, 3, 2), r, r)  # rows v, columns u
            conv = f"{prefix}.carve_planes.convs.{i}"
            h = leaky_relu(conv2d_3x3(proj, s[f"{conv}.0.weight"], s[f"{conv}.0.bias"]))
            carve_planes.append(conv2d_3x3(h, s[f"{conv}.2.weight"], s[f"{conv}.2.bias"]))
        return np.concatenate([latent_planes, np.stack(carve_planes, 1)], 2).astype(F32)

    def _carve_volume(self, prefix: str, carved: np.ndarray) -> np.ndarray | None:
        """completion.CarveVolume's convolutions: carved (G_c^3,) -> (C_v, G_c/2, ...), or
        None for a net without the 3D branch."""
        if self.cfg.volume_channels <= 0:
            return None
        g, s = self.cfg.carve_res, self.state
        x = carved.reshape(1, g, g, g)
        for index, stride, dilation in ((0, 1, 1), (2, 2, 1), (4, 1, 1), (6, 1, 2)):
            if index:
                x = leaky_relu(x)
            x = conv3d_3x3x3(x, s[f"{prefix}.carve_volume.net.{index}.weight"],
                             s[f"{prefix}.carve_volume.net.{index}.bias"], stride, dilation)
        return x

    def _query(self, prefix: str, planes: np.ndarray, carved: np.ndarray,
               points: np.ndarray) -> np.ndarray:
        """ResidualGRAF.query at any points: planes (3, C', R, R), carved (G_c^3,), points
        (Q, 3) canonical -> sigma (Q,)."""
        feat = sum(sample_plane(planes[i], points[:, u], points[:, v])
                   for i, (u, v) in enumerate(PLANE_AXES))  # (Q, C')
        c = trilinear(carved, points)
        local = np.concatenate([feat, c[:, None], points], -1)
        residual = mlp(local, self._layers(f"{prefix}.mlp", 3))[:, 0]
        volume = self._carve_volume(prefix, carved)
        if volume is not None:
            vol = trilinear_border(volume, points)
            residual = residual + mlp(np.concatenate([vol, local], -1),
                                      self._layers(f"{prefix}.volume_mlp", 3))[:, 0]
        sigma = F32(SIGMA_HALF) + F32(self.cfg.prior_logit) * (F32(2.0) * c - F32(1.0)) + residual
        inside = (np.abs(points) <= 1.0).all(-1)
        return np.where(inside, sigma, F32(OUTSIDE_SIGMA)).astype(F32)

    def query_grid(self, out: NumpyCompletion, i: int, cells: int) -> np.ndarray:
        """Object-GRAF sigma of object i at the centres of a cells^3 grid over its cube
        (x slowest) -> (G, G, G), separably (module docstring)."""
        coords = voxel_coords(cells)
        along = sample_matrix(coords, self.cfg.triplane_res)  # (G, R)
        planes = out.object_planes[i]
        sampled = (np.einsum("is,jr,crs->ijc", along, along, planes[0], optimize=True),
                   np.einsum("is,kr,crs->ikc", along, along, planes[1], optimize=True),
                   np.einsum("js,kr,crs->jkc", along, along, planes[2], optimize=True))
        decoders = [(self._layers("object_graf.mlp", 3), None)]
        volume = self._carve_volume("object_graf", out.carved_object[i])
        if volume is not None:
            to_volume = border_matrix(coords, volume.shape[1])  # (G, G_c / 2)
            vol = np.einsum("ai,bj,ck,vijk->abcv", to_volume, to_volume, to_volume, volume,
                            optimize=True)  # (G, G, G, C_v)
            decoders.append((self._layers("object_graf.volume_mlp", 3), vol))
        g_c = self.cfg.carve_res
        to_cells = sample_matrix(coords, g_c)  # (G, G_c)
        carved = np.einsum("ai,bj,ck,ijk->abc", to_cells, to_cells, to_cells,
                           out.carved_object[i].reshape(g_c, g_c, g_c), optimize=True)
        tables = [self._first_layer_tables(layers[0], vol, sampled, coords)
                  for layers, vol in decoders]
        sigma = np.empty((cells, cells, cells), F32)
        for x in range(cells):  # one x slice at a time keeps the (G, G, H) block in cache
            residual = np.zeros((cells, cells), F32)
            for ((_, (w2, b2), (w3, b3)), vol), (a_xy, a_xz, a_yz, w_carved, w_vol) in zip(
                    decoders, tables):
                h = a_xy[x][:, None] + a_xz[x][None] + a_yz + carved[x][..., None] * w_carved
                if vol is not None:
                    h = h + vol[x] @ w_vol.T
                h = leaky_relu(leaky_relu(h.astype(F32)) @ w2.T + b2)
                residual += (h @ w3.T + b3)[..., 0]
            sigma[x] = (F32(SIGMA_HALF) + F32(self.cfg.prior_logit)
                        * (F32(2.0) * carved[x] - F32(1.0)) + residual)
        return sigma

    def _first_layer_tables(self, first: tuple, vol, sampled: tuple, coords: np.ndarray):
        """A decoder's first linear layer split over its inputs on the grid: the (x, y),
        (x, z), (y, z) tables of the planes' and the point's terms (bias in the first), the
        carving's weight column and the 3D features' weights (None without them)."""
        w1, b1 = first
        width = self.cfg.triplane_channels + self.cfg.carve_channels
        w_vol = None
        if vol is not None:
            w_vol, w1 = w1[:, :vol.shape[-1]], w1[:, vol.shape[-1]:]
        w_feat, w_carved, w_point = w1[:, :width], w1[:, width], w1[:, width + 1:]
        p_xy, p_xz, p_yz = sampled
        a_xy = (p_xy @ w_feat.T + coords[:, None, None] * w_point[:, 0]
                + coords[None, :, None] * w_point[:, 1] + b1)  # (G_x, G_y, H)
        a_xz = p_xz @ w_feat.T + coords[None, :, None] * w_point[:, 2]  # (G_x, G_z, H)
        a_yz = p_yz @ w_feat.T  # (G_y, G_z, H)
        return a_xy, a_xz, a_yz, w_carved, w_vol

    def forward(self, points_table, colors, boxes: CubeBoxes, carved) -> NumpyCompletion:
        """CompletionNet.forward in eval mode: points_table (B, N, 3) metres, colors (B, N, 3)
        in [0, 1], boxes: the geometric boxes' cubes, carved (B, G_c^3) in [0, 1]."""
        cfg = self.cfg
        points_table, colors, carved = (np.asarray(a, F32) for a in (points_table, colors,
                                                                     carved))
        can, feat = self._inputs(boxes, points_table, colors, carved)
        e_k = self._encode("shape_encoder", can, feat)
        shape_planes = self._planes("shape_graf", np.concatenate([e_k, boxes.features()], -1),
                                    carved)
        vox = voxel_centres(cfg.shape_voxels)
        shape_phi = np.stack([occupancy_from_sigma(self._query("shape_graf", shape_planes[b],
                                                               carved[b], vox))
                              for b in range(len(carved))])
        object_boxes = self._refit(boxes, shape_phi, points_table, vox)
        grid = voxel_centres(cfg.carve_res)[None].repeat(len(carved), 0)
        in_shape = boxes.canonical(object_boxes.table(grid))  # (B, G_c^3, 3)
        carved_object = np.stack([trilinear(carved[b], in_shape[b]) for b in range(len(carved))])
        can, feat = self._inputs(object_boxes, points_table, colors, carved_object)
        mu = self._encode("object_encoder.encoder", can, feat)[:, :cfg.latent_dim]
        planes = self._planes("object_graf", np.concatenate([mu, object_boxes.features()], -1),
                              carved_object)
        return NumpyCompletion(object_boxes, planes, carved_object, mu)

    def _refit(self, boxes: CubeBoxes, shape_phi, points_table, vox) -> CubeBoxes:
        """CompletionNet.refit_boxes: upright min-volume box over the shape voxels with phi
        above phi_T and the observed points."""
        vox_table = boxes.table(np.broadcast_to(vox, (len(shape_phi), *vox.shape)))
        fitted = [fit_min_volume_box(np.concatenate(
            [points_table[b], vox_table[b][shape_phi[b] > self.cfg.occupancy_threshold]]),
            upright=True) for b in range(len(shape_phi))]
        return cube_boxes(np.stack([f.center for f in fitted]),
                          np.stack([f.rotation for f in fitted]),
                          np.stack([np.maximum(f.extents, 1e-3) for f in fitted]), self.cfg)


class NumpyRunner:
    """completion_backend.CompletionRunner on NumpyCompletionNet."""

    def __init__(self, cfg: CompletionConfig, state: dict[str, np.ndarray]):
        self.cfg = cfg
        self.net = NumpyCompletionNet(cfg, state)

    def learned_shapes(self, objects: list[ObjectEstimate], seed: int, voxel_m: float
                       ) -> list[LearnedShape]:
        from real2sim.native import fixed_blas_threads

        pts, cols, centers, rotations, extents, carved = object_arrays(objects, self.cfg, seed)
        with fixed_blas_threads():  # the same grids whatever OMP_NUM_THREADS is (real2sim.native)
            out = self.net.forward(pts, cols, cube_boxes(centers, rotations, extents, self.cfg),
                                   carved)
            phis = [occupancy_from_sigma(self.net.query_grid(
                out, i, grid_cells(float(out.object_boxes.size[i]), voxel_m)))
                for i in range(len(objects))]
        boxes, shapes = out.object_boxes, []
        for i, phi in enumerate(phis):
            size = float(boxes.size[i])
            box = OrientedBox(center=boxes.center[i].astype(float),
                              rotation=boxes.rotation[i].astype(float),
                              extents=boxes.extents[i].astype(float))
            shapes.append(LearnedShape(box, cube_grid(phi, size, self.net.iso_level),
                                       out.z_mu[i]))
        return shapes

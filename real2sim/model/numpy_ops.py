"""The few network operations CompletionNet's inference needs, in NumPy float32, each with the
exact semantics of the torch call it replaces (named in its docstring), so that the NumPy
forward (model/completion_numpy.py) agrees with the torch net to float rounding.

Letters (STYLE.md): B batch, N points, Q queries, M neighbours, K kernel points, C channels,
H W image rows and columns, G grid cells per edge.
"""
from __future__ import annotations

import numpy as np

F32 = np.float32


def leaky_relu(x: np.ndarray, slope: float = 0.1) -> np.ndarray:
    """max(x, slope x) for 0 < slope < 1: the same values as where(x >= 0, x, slope x)."""
    return np.maximum(x, x * F32(slope))


def mlp(x: np.ndarray, layers: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """backbone.make_mlp: Linear layers (weight (out, in), bias (out,)) with LeakyReLU(0.1)
    between them, none after the last; x (..., in) -> (..., out)."""
    for i, (weight, bias) in enumerate(layers):
        x = x @ weight.T + bias
        if i < len(layers) - 1:
            x = leaky_relu(x)
    return x


def softplus(x: np.ndarray) -> np.ndarray:
    """F.softplus (beta 1, threshold 20: linear above it)."""
    return np.where(x > 20, x, np.log1p(np.exp(np.minimum(x, 20)))).astype(F32)


def occupancy_from_sigma(sigma: np.ndarray) -> np.ndarray:
    """triplane.occupancy_from_sigma: phi = tanh(softplus(sigma))."""
    return np.tanh(softplus(sigma))


def group_norm(x: np.ndarray, groups: int, weight: np.ndarray, bias: np.ndarray,
               eps: float = 1e-5) -> np.ndarray:
    """nn.GroupNorm over the channels of x (B, N, C): statistics per sample and group of C /
    groups channels over all N points (biased variance)."""
    b, n, c = x.shape
    g = x.reshape(b, n, groups, c // groups)
    mean = g.mean(axis=(1, 3), keepdims=True)
    var = ((g - mean) ** 2).mean(axis=(1, 3), keepdims=True)
    out = ((g - mean) / np.sqrt(var + F32(eps))).reshape(b, n, c)
    return out * weight + bias


def nearest_neighbours(query: np.ndarray, support: np.ndarray, num: int, radius: float
                       ) -> tuple[np.ndarray, np.ndarray]:
    """kpconv.find_neighbours: indices (B, Q, M) of the M nearest support points of each
    query, nearest first, and a (B, Q, M) bool mask of those within radius. Distances as
    torch.cdist computes them (one product of padded vectors, [-2q, |q|^2, 1].[s, 1, |s|^2],
    clamped at 0): the radius test is a hard threshold, so the closer the distances agree,
    the fewer neighbours differ between the two runtimes."""
    num = min(num, support.shape[1])
    q_norm = (query * query).sum(-1, keepdims=True)
    s_norm = (support * support).sum(-1, keepdims=True)
    q_pad = np.concatenate([F32(-2.0) * query, q_norm, np.ones_like(q_norm)], -1)
    s_pad = np.concatenate([support, np.ones_like(s_norm), s_norm], -1)
    dist = np.sqrt(np.maximum(q_pad @ s_pad.transpose(0, 2, 1), F32(0.0)))  # (B, Q, N)
    idx = np.argpartition(dist, num - 1, axis=-1)[..., :num] if num < dist.shape[-1] \
        else np.broadcast_to(np.arange(dist.shape[-1]), dist.shape).copy()
    d = np.take_along_axis(dist, idx, -1)
    order = np.argsort(d, axis=-1, kind="stable")
    idx, d = np.take_along_axis(idx, order, -1), np.take_along_axis(d, order, -1)
    return idx, d <= F32(radius)


def gather_points(values: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """values (B, N, C) at idx (B, Q, M) -> (B, Q, M, C)."""
    return values[np.arange(values.shape[0])[:, None, None], idx]


def resize_matrix(size_in: int, size_out: int) -> np.ndarray:
    """(size_out, size_in) linear-interpolation weights of F.interpolate(mode="bilinear",
    align_corners=False) along one axis (source index clamped at 0 as torch does)."""
    src = np.maximum((np.arange(size_out) + 0.5) * (size_in / size_out) - 0.5, 0.0)
    i0 = np.floor(src).astype(int)
    i1 = np.minimum(i0 + 1, size_in - 1)
    frac = (src - i0).astype(F32)
    out = np.zeros((size_out, size_in), F32)
    rows = np.arange(size_out)
    np.add.at(out, (rows, i0), F32(1.0) - frac)
    np.add.at(out, (rows, i1), frac)
    return out


def resize_bilinear(x: np.ndarray, height: int, width: int) -> np.ndarray:
    """F.interpolate(x, size=(height, width), mode="bilinear", align_corners=False) of x
    (B, C, H, W); also the scale_factor=2 upsampling when (height, width) = 2 (H, W)."""
    rows = resize_matrix(x.shape[-2], height)
    cols = resize_matrix(x.shape[-1], width)
    return np.einsum("hi,bcij,wj->bchw", rows, x, cols, optimize=True).astype(F32)


def conv2d_3x3(x: np.ndarray, weight: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """nn.Conv2d(kernel 3, padding 1, stride 1) of x (B, C_in, H, W); weight (C_out, C_in, 3,
    3) -> (B, C_out, H, W)."""
    b, c, h, w = x.shape
    padded = np.pad(x, ((0, 0), (0, 0), (1, 1), (1, 1)))
    cols = np.stack([padded[:, :, dy:dy + h, dx:dx + w] for dy in range(3) for dx in range(3)],
                    axis=2)  # (B, C_in, 9, H, W), the weight's (C_in, ky, kx) order
    out = weight.reshape(weight.shape[0], -1) @ cols.reshape(b, c * 9, h * w)
    return (out + bias[:, None]).reshape(b, -1, h, w)


def linear_weights(coords: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """grid_sample(align_corners=False, padding zeros) along one axis: for coordinates in
    [-1, 1] the lower cell index, its weight and the upper cell's weight, a weight set to 0
    where its cell lies outside [0, size)."""
    pos = ((coords + F32(1.0)) * F32(size) - F32(1.0)) / F32(2.0)
    i0 = np.floor(pos).astype(np.int64)
    w1 = (pos - i0).astype(F32)
    w0 = F32(1.0) - w1
    w0 = np.where((i0 >= 0) & (i0 < size), w0, F32(0.0))
    w1 = np.where((i0 + 1 >= 0) & (i0 + 1 < size), w1, F32(0.0))
    return i0, w0, w1


def sample_plane(plane: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """F.grid_sample(mode="bilinear", padding zeros, align_corners=False) of one plane (C, H, W)
    at (N,) width coordinates u and height coordinates v in [-1, 1] -> (N, C)."""
    c, h, w = plane.shape
    flat = plane.reshape(c, h * w).T  # (H W, C)
    iu, wu0, wu1 = linear_weights(u, w)
    iv, wv0, wv1 = linear_weights(v, h)
    out = np.zeros((len(u), c), F32)
    for du, wu in ((0, wu0), (1, wu1)):
        for dv, wv in ((0, wv0), (1, wv1)):
            cell = np.clip(iv + dv, 0, h - 1) * w + np.clip(iu + du, 0, w - 1)
            out += (wu * wv)[:, None] * flat[cell]
    return out


def trilinear(values: np.ndarray, points: np.ndarray) -> np.ndarray:
    """compose.interpolate_voxels of one C-order field (G^3,) at (N, 3) canonical points
    (x slowest) -> (N,), 0 outside."""
    g = round(len(values) ** (1.0 / 3.0))
    axes = [linear_weights(points[:, a], g) for a in range(3)]
    out = np.zeros(len(points), F32)
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                weight = axes[0][1 + dx] * axes[1][1 + dy] * axes[2][1 + dz]
                ix, iy, iz = (np.clip(axes[a][0] + d, 0, g - 1)
                              for a, d in zip(range(3), (dx, dy, dz)))
                out += weight * values[(ix * g + iy) * g + iz]
    return out


def sample_matrix(coords: np.ndarray, size: int) -> np.ndarray:
    """(len(coords), size) weights of linear_weights: sampling a regular set of coordinates
    along one axis becomes a matrix product."""
    i0, w0, w1 = linear_weights(coords, size)
    out = np.zeros((len(coords), size + 2), F32)  # two guard columns take the outside cells
    rows = np.arange(len(coords))
    np.add.at(out, (rows, np.clip(i0, -1, size) + 1), w0)
    np.add.at(out, (rows, np.clip(i0 + 1, -1, size) + 1), w1)
    return out[:, 1:-1]


def conv3d_3x3x3(x: np.ndarray, weight: np.ndarray, bias: np.ndarray, stride: int = 1,
                 dilation: int = 1) -> np.ndarray:
    """nn.Conv3d(kernel 3, padding = dilation) of x (C_in, D, H, W); weight (C_out, C_in, 3, 3,
    3) -> (C_out, D', H', W'), D' = ceil(D / stride)."""
    c, d, h, w = x.shape
    pad = dilation
    padded = np.pad(x, ((0, 0), (pad, pad), (pad, pad), (pad, pad)))
    od, oh, ow = (-(-n // stride) for n in (d, h, w))
    taps = [padded[:, kz * dilation:kz * dilation + stride * od:stride,
                   ky * dilation:ky * dilation + stride * oh:stride,
                   kx * dilation:kx * dilation + stride * ow:stride]
            for kz in range(3) for ky in range(3) for kx in range(3)]
    cols = np.stack(taps, axis=1)  # (C_in, 27, D', H', W'), the weight's (C_in, kz, ky, kx)
    out = weight.reshape(weight.shape[0], -1) @ cols.reshape(c * 27, -1)
    return (out + bias[:, None]).reshape(-1, od, oh, ow).astype(F32)


def border_weights(coords: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """grid_sample(align_corners=False, padding "border") along one axis: the lower cell
    index, its weight and the upper cell's weight; coordinates beyond the outer cell centres
    read the outer cell."""
    pos = np.clip(((coords + F32(1.0)) * F32(size) - F32(1.0)) / F32(2.0), 0, size - 1)
    i0 = np.minimum(np.floor(pos).astype(np.int64), size - 1)
    w1 = (pos - i0).astype(F32)
    return i0, F32(1.0) - w1, w1


def border_matrix(coords: np.ndarray, size: int) -> np.ndarray:
    """(len(coords), size) weights of border_weights (sample_matrix with border padding)."""
    i0, w0, w1 = border_weights(coords, size)
    out = np.zeros((len(coords), size), F32)
    rows = np.arange(len(coords))
    np.add.at(out, (rows, i0), w0)
    np.add.at(out, (rows, np.minimum(i0 + 1, size - 1)), w1)
    return out


def trilinear_border(volume: np.ndarray, points: np.ndarray) -> np.ndarray:
    """grid_sample(bilinear, padding "border", align_corners=False) of a feature volume
    (C, G_x, G_y, G_z) at (N, 3) canonical points (x, y, z) -> (N, C)."""
    c = volume.shape[0]
    flat = volume.reshape(c, -1).T  # (G^3, C), x slowest
    gx, gy, gz = volume.shape[1:]
    (ix, x0, x1), (iy, y0, y1), (iz, z0, z1) = (border_weights(points[:, a], g)
                                                 for a, g in enumerate((gx, gy, gz)))
    out = np.zeros((len(points), c), F32)
    for dx, wx in ((0, x0), (1, x1)):
        for dy, wy in ((0, y0), (1, y1)):
            for dz, wz in ((0, z0), (1, z1)):
                cell = ((np.minimum(ix + dx, gx - 1) * gy + np.minimum(iy + dy, gy - 1)) * gz
                        + np.minimum(iz + dz, gz - 1))
                out += (wx * wy * wz)[:, None] * flat[cell]
    return out

"""Orthographic, z-buffered point renderer in plain torch (RVT's virtual views, no PyTorch3D).

The scene bounds are fitted into a cube (centre = bounds centre, half side = half the largest
extent) so that every view has square pixels of the same metric size and the pixel grid of
each view lines up with a voxel grid of the cube: pixel (row, col) of a view covers voxel
indices along two cube axes. Decoding relies on this (see decode.py).

Each view is a rotation whose rows are the image's right, down and forward (viewing) axes in
the base frame; all are signed base axes, right x down = forward.
"""

from __future__ import annotations

import numpy as np
import torch

from racer_real.contracts import SceneBounds

#: (right, down, forward) of each view as base-frame unit vectors. "front" looks from +X (where the
#: real camera stands) towards the robot, "left" from +Y, "top" straight down with +X at the top.
VIEW_AXES: dict[str, tuple[tuple[int, int, int], ...]] = {
    "top": ((0, -1, 0), (-1, 0, 0), (0, 0, -1)),
    "front": ((0, 1, 0), (0, 0, -1), (-1, 0, 0)),
    "back": ((0, -1, 0), (0, 0, -1), (1, 0, 0)),
    "left": ((-1, 0, 0), (0, 0, -1), (0, -1, 0)),
    "right": ((1, 0, 0), (0, 0, -1), (0, 1, 0)),
}

#: Channels of a rendered view: RGB (0..1), depth (0 near .. 1 far, 0 where empty), cube xyz (-1..1).
RENDER_CHANNELS = 7


def view_matrices(views: tuple[str, ...]) -> torch.Tensor:
    """(V, 3, 3) rotations, rows = right, down, forward."""
    return torch.tensor([VIEW_AXES[v] for v in views], dtype=torch.float32)


class Cube:
    """The cube the scene bounds are fitted into; maps base-frame metres <-> cube coordinates in [-1, 1]."""

    def __init__(self, bounds: SceneBounds):
        self.center = torch.tensor(bounds.center, dtype=torch.float32)
        self.half_m = float(np.max(bounds.size) / 2)
        self.lower = torch.tensor(bounds.lower, dtype=torch.float32)
        self.upper = torch.tensor(bounds.upper, dtype=torch.float32)

    def to_cube(self, p_m: torch.Tensor) -> torch.Tensor:
        return (p_m - self.center.to(p_m)) / self.half_m

    def to_base(self, q: torch.Tensor) -> torch.Tensor:
        return q * self.half_m + self.center.to(q)

    def inside_bounds(self, p_m: torch.Tensor) -> torch.Tensor:
        """(..., 3) -> (...) bool: inside the (non-cubic) scene bounds."""
        return ((p_m >= self.lower.to(p_m)) & (p_m <= self.upper.to(p_m))).all(-1)

    def voxel_m(self, resolution: int) -> float:
        return 2 * self.half_m / resolution


def project(q: torch.Tensor, views: torch.Tensor, size_px: int) -> torch.Tensor:
    """Cube points (B, N, 3) -> (B, V, N, 3): continuous (col, row) pixel coordinates and depth 0..1.

    Pixel centres sit at integers: col = (right + 1) / 2 * W - 0.5, so pixel i covers [i - .5, i + .5).
    """
    uvd = torch.einsum("vij,bnj->bvni", views.to(q), q)  # (B, V, N, 3) in [-1, 1]
    pix = (uvd[..., :2] + 1) / 2 * size_px - 0.5
    depth = (uvd[..., 2:] + 1) / 2
    return torch.cat([pix, depth], dim=-1)


class PointRenderer:
    """Scatter a padded batch of coloured cube points into V virtual orthographic images."""

    def __init__(self, views: tuple[str, ...], size_px: int, point_radius_px: int = 0):
        self.views = tuple(views)
        self.size_px = size_px
        self.matrices = view_matrices(self.views)
        r = point_radius_px
        offsets = [(dr, dc) for dr in range(-r, r + 1) for dc in range(-r, r + 1)]
        self.offsets = torch.tensor(offsets, dtype=torch.long)  # (K, 2) splat pattern

    def __call__(self, q: torch.Tensor, colors: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
        """q (B, N, 3) cube coords, colors (B, N, 3) 0..1, valid (B, N) bool -> (B, V, 7, H, W).

        Where several points fall in one pixel the nearest wins (smallest depth, then lowest index),
        so the result does not depend on scatter order and is deterministic.
        """
        B, N, _ = q.shape
        V, S, K = len(self.views), self.size_px, len(self.offsets)
        dev = q.device
        proj = project(q, self.matrices, S)  # (B, V, N, 3)
        col = torch.floor(proj[..., 0] + 0.5).long()  # nearest pixel centre
        row = torch.floor(proj[..., 1] + 0.5).long()
        depth = proj[..., 2]
        inside = valid[:, None, :] & (q.abs() <= 1).all(-1)[:, None, :]  # (B, V, N)
        offs = self.offsets.to(dev)
        row = row[..., None] + offs[:, 0]  # (B, V, N, K)
        col = col[..., None] + offs[:, 1]
        inside = inside[..., None] & (row >= 0) & (row < S) & (col >= 0) & (col < S)
        b = torch.arange(B, device=dev).view(B, 1, 1, 1)
        v = torch.arange(V, device=dev).view(1, V, 1, 1)
        n_pixels = B * V * S * S
        flat = ((b * V + v) * S + row) * S + col
        flat = torch.where(inside, flat, torch.full_like(flat, n_pixels)).reshape(-1)  # misses go to a spare slot
        depth_k = depth[..., None].expand(B, V, N, K).reshape(-1)
        zbuf = torch.full((n_pixels + 1,), float("inf"), device=dev)
        zbuf = zbuf.scatter_reduce(0, flat, depth_k, reduce="amin")
        point_id = torch.arange(N, device=dev).view(1, 1, N, 1).expand(B, V, N, K).reshape(-1)
        nearest = depth_k <= zbuf[flat]
        winner = torch.full((n_pixels + 1,), N, dtype=torch.long, device=dev)
        winner = winner.scatter_reduce(0, flat, torch.where(nearest, point_id, N), reduce="amin")[:-1]
        hit = winner < N
        feats = torch.cat([colors, q], dim=-1).reshape(B * N, 6)  # (B*N, rgb + xyz)
        pixel_batch = torch.arange(n_pixels, device=dev) // (V * S * S)
        gathered = feats[(pixel_batch * N + winner.clamp(max=N - 1))]  # (n_pixels, 6)
        gathered = gathered * hit[:, None]
        z = torch.where(hit, zbuf[:-1], torch.zeros((), device=dev))
        img = torch.cat([gathered[:, :3], z[:, None], gathered[:, 3:]], dim=1)  # (n_pixels, 7)
        return img.view(B, V, S, S, RENDER_CHANNELS).permute(0, 1, 4, 2, 3).contiguous()  # (B, V, 7, H, W)


def heatmap_targets(q_target: torch.Tensor, views: torch.Tensor, size_px: int, sigma_px: float) -> torch.Tensor:
    """Target cube points (B, 3) -> (B, V, H, W) Gaussian heatmaps (sigma in pixels), each summing to 1."""
    pix = project(q_target[:, None, :], views, size_px)[:, :, 0, :2]  # (B, V, 2): col, row
    grid = torch.arange(size_px, dtype=q_target.dtype, device=q_target.device)
    dc = (grid.view(1, 1, 1, -1) - pix[..., 0, None, None]) ** 2  # (B, V, 1, W)
    dr = (grid.view(1, 1, -1, 1) - pix[..., 1, None, None]) ** 2  # (B, V, H, 1)
    logits = -(dr + dc) / (2 * sigma_px**2)
    return torch.softmax(logits.flatten(2), dim=-1).view(*logits.shape)

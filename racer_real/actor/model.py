"""The multi-view transformer (RVT's MVT), readable top to bottom.

images (B, V, 7, H, W) + proprio (B, 9) + language tokens (B, L, Dl)
  -> stem conv -> patchify -> + proprio + view/patch embeddings
  -> per-view layers (attention inside each view; optionally FiLM-conditioned on the language)
  -> joint layers (all views' patches and the language tokens; padded tokens masked)
  -> heatmap decoder per view (translation) and a global head (rotation bins, gripper, collision),
     optionally fed by a small CNN over a window of each view around the target (rotation_crop_px).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from racer_real.actor.config import ActorConfig
from racer_real.actor.render import RENDER_CHANNELS

#: gripper open (1), gripper width / 0.08 m (1), EE position in cube coords (3), EE quaternion xyzw (4).
#: No timestep: RACER drops it because it hurts the language controllability.
PROPRIO_DIM = 9
PIXEL_LOC_CHANNELS = 2  # (col, row) in [-1, 1], RVT's pixel-location input


class Block(nn.Module):
    """Pre-norm transformer block; `keep` (B, T) masks keys that are padding."""

    def __init__(self, width: int, heads: int, mlp_ratio: float, dropout: float):
        super().__init__()
        self.heads = heads
        self.norm1 = nn.LayerNorm(width)
        self.qkv = nn.Linear(width, 3 * width)
        self.proj = nn.Linear(width, width)
        self.norm2 = nn.LayerNorm(width)
        hidden = int(width * mlp_ratio)
        self.mlp = nn.Sequential(nn.Linear(width, hidden), nn.GELU(), nn.Linear(hidden, width), nn.Dropout(dropout))
        self.dropout = dropout

    def forward(self, x: torch.Tensor, keep: torch.Tensor | None = None) -> torch.Tensor:
        B, T, D = x.shape
        q, k, v = self.qkv(self.norm1(x)).view(B, T, 3, self.heads, D // self.heads).permute(2, 0, 3, 1, 4)
        mask = None if keep is None else keep[:, None, None, :]  # (B, 1, 1, T): True = attend
        a = F.scaled_dot_product_attention(q, k, v, attn_mask=mask, dropout_p=self.dropout if self.training else 0.0)
        x = x + self.proj(a.transpose(1, 2).reshape(B, T, D))  # (B, T, D)
        return x + self.mlp(self.norm2(x))


class MultiViewTransformer(nn.Module):
    def __init__(self, config: ActorConfig, language_dim: int):
        super().__init__()
        c = config
        self.config = c
        V, P, D, C = len(c.views), c.patches_per_side**2, c.width, c.decoder_channels
        self.n_views, self.patch = V, c.patch_size_px
        in_ch = RENDER_CHANNELS + PIXEL_LOC_CHANNELS
        self.stem = nn.Sequential(nn.Conv2d(in_ch, C, 3, padding=1), nn.GELU())
        self.patchify = nn.Conv2d(C, D, c.patch_size_px, stride=c.patch_size_px)
        self.proprio = nn.Linear(PROPRIO_DIM, D)
        self.view_pos = nn.Parameter(torch.randn(V, P, D) * 0.02)  # one embedding per (view, patch)
        self.language = nn.Linear(language_dim, D)
        self.language_pos = nn.Parameter(torch.randn(c.max_language_tokens, D) * 0.02)
        self.per_view = nn.ModuleList(Block(D, c.heads, c.mlp_ratio, c.dropout) for _ in range(c.per_view_layers))
        if c.language_film:
            # (scale, shift) per per-view block; zero weights make it the identity at the start.
            self.film = nn.Linear(D, 2 * D * c.per_view_layers)
            nn.init.zeros_(self.film.weight)
            nn.init.zeros_(self.film.bias)
        self.joint = nn.ModuleList(Block(D, c.heads, c.mlp_ratio, c.dropout) for _ in range(c.joint_layers))
        self.norm = nn.LayerNorm(D)
        # Translation: each patch token unfolds into its patch x patch pixels (pixel shuffle), then a
        # conv mixes them with the full-resolution stem features.
        self.unpatch = nn.Linear(D, c.patch_size_px**2 * C)
        self.heatmap = nn.Sequential(nn.Conv2d(2 * C, C, 3, padding=1), nn.GELU(), nn.Conv2d(C, 1, 1))
        # Rotation, gripper, collision from each view's max-pooled and heatmap-weighted tokens (as RVT).
        n_out = 3 * c.rotation_bins + 2 + 2
        n_in = V * (2 * D + (C if c.local_rotation_features else 0) + (D if c.rotation_crop_px else 0))
        if c.rotation_crop_px:
            side = c.rotation_crop_px // 4  # two stride-2 convolutions
            self.crop_encoder = nn.Sequential(
                nn.Conv2d(RENDER_CHANNELS, 32, 3, padding=1), nn.GELU(),
                nn.Conv2d(32, 64, 3, stride=2, padding=1), nn.GELU(),
                nn.Conv2d(64, 64, 3, stride=2, padding=1), nn.GELU(),
                nn.Flatten(), nn.Linear(64 * side * side, D))  # flattened, not pooled: the layout is the yaw
        self.global_head = nn.Sequential(nn.Linear(n_in, D), nn.GELU(), nn.Linear(D, n_out))
        S = c.image_size_px
        grid = torch.linspace(-1, 1, S)
        self.register_buffer("pixel_loc", torch.stack(torch.meshgrid(grid, grid, indexing="xy")), persistent=False)

    def forward(self, images: torch.Tensor, proprio: torch.Tensor, lang: torch.Tensor,
                lang_mask: torch.Tensor, focus: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """`focus` (B, V, S, S), per-view probabilities summing to 1: where to pool the rotation
        features in training (the target heatmap, as RVT-2); None pools at the predicted heatmap."""
        c = self.config
        B, V, _, S, _ = images.shape
        p, g, D = self.patch, c.patches_per_side, c.width
        x = images.flatten(0, 1)  # (B*V, 7, S, S)
        x = torch.cat([x, self.pixel_loc.expand(B * V, -1, -1, -1)], dim=1)  # (B*V, 9, S, S)
        stem = self.stem(x)  # (B*V, C, S, S)
        tok = self.patchify(stem).flatten(2).transpose(1, 2)  # (B*V, P, D)
        tok = tok + self.proprio(proprio).repeat_interleave(V, dim=0)[:, None, :]
        tok = tok + self.view_pos.repeat(B, 1, 1)
        L = lang.shape[1]
        lang_tok = self.language(lang) + self.language_pos[:L]  # (B, L, D)
        if c.language_film:
            weights = lang_mask.to(lang_tok.dtype)[..., None]  # (B, L, 1)
            sentence = (lang_tok * weights).sum(1) / weights.sum(1).clamp(min=1)  # (B, D)
            film = self.film(sentence).repeat_interleave(V, dim=0).view(B * V, -1, 2, D)  # (B*V, layers, 2, D)
        for i, block in enumerate(self.per_view):
            if c.language_film:
                tok = tok * (1 + film[:, i, 0, None]) + film[:, i, 1, None]
            tok = block(tok)
        P = tok.shape[1]
        tok = tok.reshape(B, V * P, D)  # (B, V*P, D)
        keep = torch.cat([torch.ones(B, V * P, dtype=torch.bool, device=tok.device), lang_mask], dim=1)
        x = torch.cat([tok, lang_tok], dim=1)  # (B, V*P + L, D)
        for block in self.joint:
            x = block(x, keep)
        tok = self.norm(x[:, : V * P]).reshape(B * V, P, D)  # (B*V, P, D)

        up = self.unpatch(tok).view(B * V, g, g, p, p, -1)  # (B*V, gy, gx, py, px, C)
        up = up.permute(0, 5, 1, 3, 2, 4).reshape(B * V, -1, S, S)  # (B*V, C, S, S)
        heat = self.heatmap(torch.cat([up, stem], dim=1)).view(B, V, S, S)  # logits

        # Heatmap-weighted token pooling: the probability mass of each patch weights its token.
        if focus is not None and c.local_rotation_features:
            prob = focus.reshape(B * V, 1, S, S)
        else:
            prob = torch.softmax(heat.detach().flatten(2), -1).view(B * V, 1, S, S)
        w = F.avg_pool2d(prob, p).flatten(1) * p * p  # (B*V, P), sums to 1 per view
        weighted = (w[..., None] * tok).sum(1)  # (B*V, D)
        pooled = tok.max(1).values  # (B*V, D)
        parts = [weighted, pooled]
        if c.local_rotation_features:
            parts.append((prob * stem).sum((2, 3)))  # (B*V, C): the pixels under the gripper
        if c.rotation_crop_px:
            parts.append(self.crop_encoder(crop_windows(images.flatten(0, 1), self._crop_centres(heat, focus),
                                                        c.rotation_crop_px)))  # (B*V, D)
        feat = torch.cat(parts, -1).view(B, -1)
        out = self.global_head(feat)
        nb = c.rotation_bins
        return {
            "heatmap": heat,  # (B, V, S, S) logits over each view's pixels
            "rotation": out[:, : 3 * nb].view(B, 3, nb),  # logits per Euler axis
            "gripper": out[:, 3 * nb: 3 * nb + 2],  # logits: 0 = closed, 1 = open
            "collision": out[:, 3 * nb + 2:],  # logits: 0 = avoid collisions, 1 = ignore them
        }

    def _crop_centres(self, heat: torch.Tensor, focus: torch.Tensor | None) -> torch.Tensor:
        """(B*V, 2) (row, col) of each view's peak: the focus's in training, jittered by up to
        two pixels so the crop features tolerate the predicted peak's error; else the heatmap's."""
        source = heat.detach() if focus is None else focus
        S = source.shape[-1]
        peak = source.flatten(2).argmax(-1).flatten()  # (B*V,)
        centres = torch.stack([peak // S, peak % S], -1)
        if focus is not None and self.training:
            centres = (centres + torch.randint(-2, 3, centres.shape, device=centres.device)).clamp(0, S - 1)
        return centres


def crop_windows(images: torch.Tensor, centres: torch.Tensor, size: int) -> torch.Tensor:
    """(N, C, S, S) images, (N, 2) integer (row, col) centres -> (N, C, size, size) windows
    whose pixel (size // 2, size // 2) is the centre; outside the image reads as zeros."""
    half = size // 2
    padded = F.pad(images, (half, half, half, half))
    offsets = torch.arange(size, device=images.device)
    rows = (centres[:, 0, None] + offsets)[:, :, None]  # padded coordinates of the window's rows
    cols = (centres[:, 1, None] + offsets)[:, None, :]
    batch = torch.arange(images.shape[0], device=images.device)[:, None, None]
    return padded[batch, :, rows, cols].permute(0, 3, 1, 2)  # advanced indices first: (N, size, size, C)


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())

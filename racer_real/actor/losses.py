"""RVT's losses: heatmap cross-entropy against a Gaussian target, Euler-bin, gripper and collision CE."""

from __future__ import annotations

import torch
import torch.nn.functional as F


def actor_loss(outputs: dict[str, torch.Tensor], targets: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict]:
    """targets: heatmap (B, V, S, S) summing to 1 per view, rotation_bins (B, 3) long,
    gripper (B,) long (1 = open), collision (B,) long (1 = ignore). Returns (total, parts as floats)."""
    logp = torch.log_softmax(outputs["heatmap"].flatten(2), -1)  # (B, V, S*S)
    translation = -(targets["heatmap"].flatten(2) * logp).sum(-1).mean()
    nb = outputs["rotation"].shape[-1]
    rotation = F.cross_entropy(outputs["rotation"].reshape(-1, nb), targets["rotation_bins"].reshape(-1)) * 3
    gripper = F.cross_entropy(outputs["gripper"], targets["gripper"])
    collision = F.cross_entropy(outputs["collision"], targets["collision"])
    total = translation + rotation + gripper + collision
    parts = {name: float(value.detach()) for name, value in (("translation", translation), ("rotation", rotation),
                                                            ("gripper", gripper), ("collision", collision))}
    return total, parts

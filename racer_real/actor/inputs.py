"""Turns an `ActorBatch` into model inputs (rendered views, proprioception, language) and targets.

Shared by training and inference so the two can never disagree on a normalisation.
"""

from __future__ import annotations

import torch

from racer_real.actor.config import ActorConfig
from racer_real.actor.decode import decode_waypoints, quat_to_bins
from racer_real.actor.data import ActorBatch
from racer_real.actor.language import LanguageEncoder
from racer_real.actor.augment import matrix_to_quat
from racer_real.actor.render import Cube, PointRenderer, heatmap_targets
from racer_real.contracts import Waypoint

GRIPPER_MAX_WIDTH_M = 0.08  # Franka Hand stroke: normalises the width input to 0..1


class ActorInputs:
    def __init__(self, config: ActorConfig, language: LanguageEncoder):
        self.config = config
        self.cube = Cube(config.bounds)
        self.renderer = PointRenderer(config.views, config.image_size_px, config.point_radius_px)
        self.language = language

    @property
    def view_matrices(self) -> torch.Tensor:
        return self.renderer.matrices

    def waypoints(self, outputs: dict[str, torch.Tensor]) -> list[Waypoint]:
        """The model's outputs for these inputs, decoded (with this config's rotation bins)."""
        return decode_waypoints(outputs, self.view_matrices, self.cube, self.config.rotation_bins_centred)

    def model_inputs(self, batch: ActorBatch, device: torch.device | str = "cpu") -> dict[str, torch.Tensor]:
        dev = torch.device(device)
        points = batch.points.to(dev)
        valid = batch.valid.to(dev) & self.cube.inside_bounds(points)  # augmentation may push points out
        images = self.renderer(self.cube.to_cube(points), batch.colors.to(dev), valid)  # (B, V, 7, S, S)
        X = batch.X_BaseEE.to(dev)
        proprio = torch.cat([
            batch.gripper_open.to(dev)[:, None], (batch.gripper_width_m.to(dev) / GRIPPER_MAX_WIDTH_M)[:, None],
            self.cube.to_cube(X[:, :3, 3]), matrix_to_quat(X[:, :3, :3]),
        ], dim=1)  # (B, 9)
        lang, mask = self.language.encode(batch.texts)
        return {"images": images, "proprio": proprio, "lang": lang.to(dev), "lang_mask": mask.to(dev)}

    def targets(self, batch: ActorBatch, device: torch.device | str = "cpu") -> dict[str, torch.Tensor]:
        dev = torch.device(device)
        q = self.cube.to_cube(batch.target_position.to(dev))
        c = self.config
        bins = quat_to_bins(batch.target_quat.cpu().numpy(), c.rotation_bins, c.rotation_bins_centred)
        return {
            "heatmap": heatmap_targets(q, self.view_matrices.to(dev), self.config.image_size_px,
                                       self.config.heatmap_sigma_px),
            "rotation_bins": torch.from_numpy(bins).to(dev),
            "gripper": batch.target_gripper_open.to(dev),
            "collision": batch.target_ignore_collision.to(dev),
        }

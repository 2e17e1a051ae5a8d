"""`ActorPolicy`: a trained actor behind the `Policy` protocol: Observation + language -> Waypoint."""

from __future__ import annotations

from pathlib import Path

import torch

from racer_real.actor.checkpoint import load_checkpoint
from racer_real.actor.config import ActorConfig
from racer_real.actor.data import collate, sample_from_observation
from racer_real.actor.decode import decode_waypoints
from racer_real.actor.inputs import ActorInputs
from racer_real.actor.language import LanguageEncoder, build_language_encoder
from racer_real.actor.model import MultiViewTransformer
from racer_real.contracts import Observation, Waypoint

# Placeholder target: samples built at inference carry no label; collate skips targets.
_NO_TARGET = Waypoint(position=(0.0, 0.0, 0.0), quat_xyzw=(0.0, 0.0, 0.0, 1.0), gripper_open=True,
                      ignore_collision=False)


class ActorPolicy:
    """Wraps a model, its config and its language encoder (all injected; see `from_checkpoint`)."""

    def __init__(self, config: ActorConfig, model: MultiViewTransformer, language: LanguageEncoder,
                 device: str | torch.device = "cpu"):
        self.config = config
        self.device = torch.device(device)
        self.model = model.to(self.device).eval()
        self.inputs = ActorInputs(config, language)

    @classmethod
    def from_checkpoint(cls, directory: str | Path, device: str | torch.device = "cpu",
                        language: LanguageEncoder | None = None,
                        language_cache_dir: str | Path | None = None) -> "ActorPolicy":
        config, model, _ = load_checkpoint(directory, device)
        language = language or build_language_encoder(config.language_encoder, config.language_model_path,
                                                      config.max_language_tokens, language_cache_dir)
        return cls(config, model, language, device)

    def predict(self, observation: Observation, goal: str, instruction: str) -> Waypoint:
        """The next waypoint for one observation, goal and current instruction."""
        return self.predict_batch([observation], [goal], [instruction])[0]

    act = predict  # the `Policy` protocol's name

    @torch.inference_mode()
    def predict_batch(self, observations: list[Observation], goals: list[str], instructions: list[str]) -> list[Waypoint]:
        """One forward pass for several robots' requests (the server batches them)."""
        if not len(observations) == len(goals) == len(instructions):
            raise ValueError(f"predict_batch needs as many goals and instructions as observations, got "
                             f"{len(observations)}, {len(goals)}, {len(instructions)}")
        c = self.config
        samples = [sample_from_observation(o, g, i, _NO_TARGET, c.bounds, c.voxel_m)
                   for o, g, i in zip(observations, goals, instructions)]
        # Subsampling at inference is seeded so one observation always gives one answer.
        batch = collate(samples, c.max_points, torch.Generator().manual_seed(0), with_targets=False)
        outputs = self.model(**self.inputs.model_inputs(batch, self.device))
        return decode_waypoints(outputs, self.inputs.view_matrices, self.inputs.cube, c.rotation_bins)

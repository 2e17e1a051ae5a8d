"""`ActorPolicy`: a trained actor behind the `Policy` protocol: Observation + language -> Waypoint."""

from __future__ import annotations

import dataclasses
import zlib
from pathlib import Path

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from racer_real.actor.augment import draw_se3, move_points, move_poses, unmove_points
from racer_real.actor.checkpoint import CONFIG, load_checkpoint
from racer_real.actor.config import STAGE_TWO_ANSWERS, ActorConfig
from racer_real.actor.data import (ActorBatch, collate, refined_by_stage_two, sample_from_observation,
                                   stage_two_centre, stage_two_sample)
from racer_real.actor.decode import decode_rotation, decode_translation
from racer_real.actor.inputs import ActorInputs
from racer_real.actor.language import LanguageEncoder, build_language_encoder
from racer_real.actor.model import MultiViewTransformer
from racer_real.contracts import Observation, Waypoint
from racer_real.errors import ConfigError

# Placeholder target: samples built at inference carry no label; collate skips targets.
_NO_TARGET = Waypoint(position=(0.0, 0.0, 0.0), quat_xyzw=(0.0, 0.0, 0.0, 1.0), gripper_open=True,
                      ignore_collision=False)


_HALF_TURN = Rotation.from_euler("z", 180, degrees=True)  # about the gripper's approach axis: same grasp


def nearer_half_turn(reference: Rotation, rotations: Rotation) -> Rotation:
    """Each of `rotations` as it is or turned half a turn about its approach axis, whichever is
    nearer `reference`: a parallel gripper grasps the same either way."""
    flipped = rotations * _HALF_TURN
    nearer = (reference.inv() * flipped).magnitude() < (reference.inv() * rotations).magnitude()
    return Rotation.from_quat(np.where(np.atleast_1d(nearer)[:, None], np.atleast_2d(flipped.as_quat()),
                                       np.atleast_2d(rotations.as_quat())))


def mean_rotation(reference_xyzw: np.ndarray, others_xyzw: np.ndarray) -> Rotation:
    """The mean of `reference` and `others` (K, 4), each other first turned by the gripper's half turn
    when that brings it nearer the reference (a parallel gripper cannot tell the two apart, so the
    predictions may split between them; their plain mean would be neither)."""
    ref = Rotation.from_quat(reference_xyzw)
    aligned = nearer_half_turn(ref, Rotation.from_quat(others_xyzw)).as_quat()
    return Rotation.from_quat(np.concatenate([ref.as_quat()[None], aligned])).mean()


def least_turn(quat_xyzw, R_current: np.ndarray) -> np.ndarray:
    """The grasp `quat_xyzw` or its half turn about the approach axis, whichever turns the wrist less
    from the current orientation `R_current` (3, 3): the same grasp for a parallel gripper, and the
    one that keeps a held object from a needless 180-degree swing (which the safety check refuses)."""
    return nearer_half_turn(Rotation.from_matrix(R_current), Rotation.from_quat(quat_xyzw)).as_quat()[0]


def _request_seed(X_BaseEE: torch.Tensor, text: str) -> int:
    return zlib.crc32(X_BaseEE.numpy().tobytes() + text.encode())


class ActorPolicy:
    """Wraps a model, its config and its language encoder (all injected; see `from_checkpoint`), and
    each second stage's model the config asks for (`stage_two`, `stage_two_closed`)."""

    def __init__(self, config: ActorConfig, model: MultiViewTransformer, language: LanguageEncoder,
                 device: str | torch.device = "cpu", stage_two: MultiViewTransformer | None = None,
                 augmentations: int = 1, least_turn: bool = False, stage_two_answers: str = "pose",
                 stage_two_max_shift_m: float = 0.0, stage_two_augmentations: int = 1,
                 stage_two_closed: MultiViewTransformer | None = None):
        """`augmentations` > 1: test-time augmentation, the answer for the observation as given and for
        `augmentations - 1` copies under the training's SE(3) augmentation, moved back and combined
        (median position, mean rotation); gripper and collision stay the plain answer's.
        `stage_two_augmentations` > 1: the same for each refiner's crops, under its own augmentation.
        `least_turn`: answer each rotation as it is or half a turn about the approach axis, whichever
        is nearer the arm's current orientation; off, the model's own answer.
        `stage_two_answers`: what a two-stage actor's second stage answers, "pose" (position and
        rotation, RVT-2), "position" or "rotation" (the other stays stage one's).
        `stage_two_max_shift_m` > 0: stage two's position stands only within this distance of stage
        one's on every axis (it was trained on crops this far off at most; further is no refinement
        but a guess from the crop's edge), else stage one's position stays. The `stage_two_*` options
        hold for `stage_two_closed` alike."""
        for key, given in (("stage_two", stage_two), ("stage_two_closed", stage_two_closed)):
            if (getattr(config, key) is None) != (given is None):
                raise ConfigError(f"an actor config with {key} needs its {key} model, and only it takes one")
        if min(augmentations, stage_two_augmentations) < 1:
            raise ConfigError(f"augmentations and stage_two_augmentations must be >= 1 (1 = none), got "
                              f"{augmentations} and {stage_two_augmentations}")
        self.augmentations = augmentations
        self.stage_two_augmentations = stage_two_augmentations
        self.least_turn = least_turn
        if stage_two_answers not in STAGE_TWO_ANSWERS:
            raise ConfigError(f"stage_two_answers must be one of {STAGE_TWO_ANSWERS}, got {stage_two_answers!r}")
        self.stage_two_answers = stage_two_answers
        if stage_two_max_shift_m < 0:
            raise ConfigError(f"stage_two_max_shift_m must be >= 0 (0 = no limit), got {stage_two_max_shift_m}")
        self.stage_two_max_shift_m = stage_two_max_shift_m
        self.config = config
        self.device = torch.device(device)
        self.model = model.to(self.device).eval()
        self.inputs = ActorInputs(config, language)
        self.stage_two = stage_two.to(self.device).eval() if stage_two is not None else None
        self.stage_two_closed = stage_two_closed.to(self.device).eval() if stage_two_closed is not None else None
        # key -> (its model, its inputs), in training order
        self.refiners = {key: (getattr(self, key), ActorInputs(stage, language))
                         for key, stage in config.refiners().items()}

    @classmethod
    def from_checkpoint(cls, directory: str | Path, device: str | torch.device = "cpu",
                        language: LanguageEncoder | None = None,
                        language_cache_dir: str | Path | None = None, augmentations: int = 1,
                        least_turn: bool = False, stage_two_answers: str = "pose",
                        stage_two_max_shift_m: float = 0.0, stage_two_augmentations: int = 1) -> "ActorPolicy":
        config, model, _ = load_checkpoint(directory, device)
        refiners = {}
        for key, stage in config.refiners().items():  # each in a folder named by its key
            stage_config, refiners[key], _ = load_checkpoint(Path(directory) / key, device)
            if stage_config != stage:
                raise ConfigError(f"{Path(directory) / key} holds another {key} than "
                                  f"{Path(directory) / CONFIG} names: retrain it")
        language = language or build_language_encoder(config.language_encoder, config.language_model_path,
                                                      config.max_language_tokens, language_cache_dir)
        return cls(config, model, language, device, refiners.get("stage_two"), augmentations, least_turn,
                   stage_two_answers, stage_two_max_shift_m, stage_two_augmentations,
                   stage_two_closed=refiners.get("stage_two_closed"))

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
        # Subsampling at inference is seeded per request so one observation always gives one answer,
        # whatever the server batched it with.
        batch = collate(samples, c.max_points, with_targets=False, seed_each=0)
        outputs = self.model(**self.inputs.model_inputs(batch, self.device))
        waypoints = self.inputs.waypoints(outputs)
        if self.augmentations > 1:
            waypoints = self._augmented(batch, waypoints, self.model, self.inputs, self.augmentations)
        if self.refiners:
            waypoints = self._refine(observations, goals, instructions, waypoints)
        if self.least_turn:
            waypoints = [dataclasses.replace(w, quat_xyzw=least_turn(w.quat_xyzw, o.X_BaseEE[:3, :3]))
                         for w, o in zip(waypoints, observations)]
        return waypoints

    def _augmented(self, batch: ActorBatch, plain: list[Waypoint], model: MultiViewTransformer, inputs: ActorInputs,
                   augmentations: int) -> list[Waypoint]:
        """Test-time augmentation of one stage (`model`, its `inputs`): `augmentations` - 1 copies of
        each request under the stage's training augmentation in one pass, combined with the plain
        answer. Seeded by each request itself: one observation, one answer, batched or not."""
        c, K, cube = inputs.config, augmentations - 1, inputs.cube
        B = len(plain)

        def each(t: torch.Tensor) -> torch.Tensor:  # request-major: b0 x K, b1 x K, ...
            return t.repeat_interleave(K, 0)

        draws = [draw_se3(torch.tensor(w.position, dtype=torch.float32).expand(K, 3), cube, c.train.augment_xyz_fraction,
                          c.train.augment_yaw_deg, torch.Generator().manual_seed(_request_seed(X, text)))
                 for w, X, text in zip(plain, batch.X_BaseEE, batch.texts)]  # per request: batching changes nothing
        R, shift = torch.cat([r for r, _ in draws]), torch.cat([t for _, t in draws])
        copies = ActorBatch(points=move_points(each(batch.points), R, shift, cube), colors=each(batch.colors),
                            valid=each(batch.valid), gripper_open=each(batch.gripper_open),
                            gripper_width_m=each(batch.gripper_width_m),
                            X_BaseEE=move_poses(each(batch.X_BaseEE), R, shift, cube),
                            texts=[t for t in batch.texts for _ in range(K)])
        outputs = model(**inputs.model_inputs(copies, self.device))
        positions = decode_translation(outputs["heatmap"], inputs.view_matrices, cube).cpu()
        positions = unmove_points(positions[:, None], R, shift, cube)[:, 0].view(B, K, 3).numpy()
        quats = decode_rotation(outputs["rotation"], c.rotation_bins_centred)
        rotations = (Rotation.from_matrix(R.numpy()).inv() * Rotation.from_quat(quats)).as_quat().reshape(B, K, 4)
        combined = []
        for w, p, q in zip(plain, positions, rotations):
            position = np.median(np.concatenate([w.position[None], p]), axis=0)
            combined.append(dataclasses.replace(w, position=position,
                                                quat_xyzw=mean_rotation(w.quat_xyzw, q).as_quat()))
        return combined

    def _refiner_of(self, observation: Observation, waypoint: Waypoint) -> str | None:
        """The refiner that answers this step: `stage_two_closed` for the closed moves it refines,
        else `stage_two` for the steps it refines, else none (stage one's answer stands)."""
        for key in ("stage_two_closed", "stage_two") if not observation.gripper_open else ("stage_two",):
            stage = getattr(self.config, key)
            if stage is not None and refined_by_stage_two(stage, waypoint, observation.X_BaseEE,
                                                          observation.gripper_open, observation.gripper_width_m):
                return key
        return None

    def _refine(self, observations, goals, instructions, waypoints: list[Waypoint]) -> list[Waypoint]:
        """Each refiner: position and rotation (or the one `stage_two_answers` names) again from a crop
        around each first-stage position of the steps it answers (`_refiner_of`)."""
        owners = [self._refiner_of(o, w) for o, w in zip(observations, waypoints)]
        refined = list(waypoints)
        for key, (model, inputs) in self.refiners.items():
            c = getattr(self.config, key)
            crops = {k: stage_two_sample(observations[k], goals[k], instructions[k], _NO_TARGET,
                                         waypoints[k].position, self.config.bounds, c, training=False)
                     for k, owner in enumerate(owners) if owner == key}
            todo = [k for k, crop in crops.items() if crop is not None]
            if not todo:
                continue
            batch = collate([crops[k] for k in todo], c.max_points, with_targets=False, seed_each=0)
            fine = inputs.waypoints(model(**inputs.model_inputs(batch, self.device)))
            if self.stage_two_augmentations > 1:
                fine = self._augmented(batch, fine, model, inputs, self.stage_two_augmentations)
            for k, f in zip(todo, fine):
                refined[k] = self._refined(c, waypoints[k], f, observations[k].gripper_open)
        return refined

    def _refined(self, stage: ActorConfig, coarse: Waypoint, fine: Waypoint, gripper_open: bool) -> Waypoint:
        """Stage one's `coarse` answer with a refiner's (`stage`'s) `fine` one, relative to its crop."""
        fine_position = fine.position + stage_two_centre(coarse.position, self.config.bounds)
        shift = np.abs(fine_position - coarse.position).max()
        trusted = self.stage_two_max_shift_m <= 0 or shift <= self.stage_two_max_shift_m
        position = fine_position if self.stage_two_answers != "rotation" and trusted else coarse.position
        # a closed gripper's move (refine_closed_moves) keeps stage one's rotation: the grasp's
        keep_rotation = self.stage_two_answers == "position" or (stage.refine_closed_moves and not gripper_open)
        return dataclasses.replace(coarse, position=position,
                                   quat_xyzw=coarse.quat_xyzw if keep_rotation else fine.quat_xyzw)

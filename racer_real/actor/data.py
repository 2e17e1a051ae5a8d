"""Training data of the actor: one `ActorSample` per keyframe, a torch Dataset and its batches."""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from racer_real.actor.config import ActorConfig
from racer_real.actor.language import format_language
from racer_real.contracts import Observation, SceneBounds, Waypoint
from racer_real.errors import DatasetError
from racer_real.perception import observation_to_cloud

#: Transitions whose action the actor must not imitate: a perturbation's action is the injected
#: mistake, and a catastrophic state has no action to learn (the supervisor asks for help there).
SKIPPED_TRANSITIONS = ("perturbation", "catastrophic")


@dataclasses.dataclass(frozen=True, kw_only=True)
class ActorSample:
    """One keyframe: the cloud and arm state it was observed with, its language and the next waypoint."""

    points: np.ndarray  # (N, 3) float32, base frame, metres, already cropped to the scene bounds
    colors: np.ndarray  # (N, 3) float32 in 0..1
    gripper_open: bool
    gripper_width_m: float
    X_BaseEE: np.ndarray  # (4, 4) end-effector pose
    language: str  # already formatted with `format_language(goal, instruction)`
    target: Waypoint
    # Training only: other wordings of the same move, formatted alike, taken in turn by the
    # sample's repeats in an epoch (`racer_real.training.data.vary_wordings`).
    rewordings: tuple[str, ...] = ()

    def __post_init__(self):
        if self.points.ndim != 2 or self.points.shape[1] != 3 or self.colors.shape != self.points.shape:
            raise DatasetError(f"sample needs points and colors of shape (N, 3), got {self.points.shape} "
                               f"and {self.colors.shape}")
        if len(self.points) == 0:
            raise DatasetError("sample has an empty point cloud: check the depth image and the scene bounds")


def sample_from_observation(observation: Observation, goal: str, instruction: str, target: Waypoint,
                            bounds: SceneBounds, voxel_m: float) -> ActorSample:
    cloud = observation_to_cloud(observation, bounds, voxel_m=voxel_m)
    return ActorSample(points=cloud.points, colors=cloud.colors, gripper_open=observation.gripper_open,
                       gripper_width_m=observation.gripper_width_m, X_BaseEE=np.asarray(observation.X_BaseEE),
                       language=format_language(goal, instruction), target=target)


def is_approach(target_position, X_BaseEE, beyond_m: float) -> bool:
    """The target lies more than `beyond_m` from the gripper across the table (x, y): an approach to
    the next object. The lifts, descents and grasps start right above or at their target."""
    return float(np.linalg.norm(np.asarray(target_position)[:2] - np.asarray(X_BaseEE)[:2, 3])) > beyond_m


def refined_by_stage_two(config: ActorConfig, target: Waypoint, X_BaseEE, gripper_open: bool,
                         gripper_width_m: float) -> bool:
    """Whether a refiner (`config`, the stage's own) trains on and refines the step to `target`:
    every step, or with `refine_open_approaches_m` only an open gripper's approach to the next
    object (with `refine_closed_moves` also a closed gripper's moves, with
    `refine_closed_below_width_m` only those of fingers closer than it), and with
    `refine_max_tilt_deg` only one pointing (nearly) straight down."""
    beyond_m = config.refine_open_approaches_m
    if gripper_open:
        chosen = is_approach(target.position, X_BaseEE, beyond_m)
    else:
        below_m = config.refine_closed_below_width_m
        chosen = config.refine_closed_moves and (below_m <= 0 or gripper_width_m < below_m)
    if beyond_m > 0 and not chosen:
        return False
    if config.refine_max_tilt_deg < 180:
        approach_z = Rotation.from_quat(target.quat_xyzw).as_matrix()[2, 2]  # base z of the gripper's +Z
        return bool(np.degrees(np.arccos(np.clip(-approach_z, -1.0, 1.0))) <= config.refine_max_tilt_deg)
    return True


def stage_two_crop(config: ActorConfig, training: bool) -> np.ndarray:
    """Half extents (3,) of the cloud a stage-two sample keeps around its centre: the stage's bounds,
    and in training also every point the SE(3) augmentation (yaw about the centre, then a shift)
    can move into them."""
    reach = np.maximum(np.abs(config.bounds_lower), np.abs(config.bounds_upper))
    if not training or not config.train.augment:
        return reach
    shift = config.train.augment_xyz_fraction * config.bounds.size
    xy = np.hypot(reach[0], reach[1]) + np.hypot(shift[0], shift[1])
    return np.array([xy, xy, reach[2] + shift[2]])


def stage_two_centre(position: np.ndarray, scene_bounds: SceneBounds) -> np.ndarray:
    """Where stage two's bounds sit for a first-stage `position`: the position, inside the scene."""
    return np.clip(np.asarray(position, dtype=float), scene_bounds.lower, scene_bounds.upper)


def stage_two_sample(observation: Observation, goal: str, instruction: str, target: Waypoint,
                     centre: np.ndarray, scene_bounds: SceneBounds, config: ActorConfig, *,
                     training: bool) -> ActorSample | None:
    """The second stage's view of one observation: the cloud again at the stage's own voxel size,
    cropped around `centre` (the first stage's position; the label's in training) and shifted so
    that `centre` is the origin, with the arm pose and the target shifted alike. None when nothing
    of the scene lies there (the first stage's answer then stands)."""
    centre = stage_two_centre(centre, scene_bounds)
    half = stage_two_crop(config, training)
    lower = np.maximum(scene_bounds.lower, centre - half)
    upper = np.minimum(scene_bounds.upper, centre + half)
    cloud = observation_to_cloud(observation, SceneBounds(lower=tuple(lower), upper=tuple(upper)),
                                 voxel_m=config.voxel_m)
    if len(cloud.points) == 0:
        return None
    X = np.array(observation.X_BaseEE, dtype=float)
    X[:3, 3] -= centre
    shifted = dataclasses.replace(target, position=np.asarray(target.position, dtype=float) - centre)
    return ActorSample(points=(cloud.points - centre).astype(np.float32), colors=cloud.colors,
                       gripper_open=observation.gripper_open, gripper_width_m=observation.gripper_width_m,
                       X_BaseEE=X, language=format_language(goal, instruction), target=shifted)


def samples_from_episodes(episodes, bounds: SceneBounds, voxel_m: float, instruction_field: str = "rich",
                          skip_transitions: tuple[str, ...] = SKIPPED_TRANSITIONS) -> list[ActorSample]:
    """Episode-store episodes -> one sample per step that has an action to imitate.

    `instruction_field` picks the label ("rich", "simple", "rich_no_failure_analysis", "heuristic");
    a step where it is still empty (not annotated yet) falls back to its heuristic instruction.
    """
    samples = []
    for episode in episodes:
        for step in episode.steps:
            if step.action is None or step.transition_type.value in skip_transitions:
                continue
            instruction = getattr(step.instructions, instruction_field) or step.instructions.heuristic
            if not instruction:
                raise DatasetError(f"episode {episode.episode_id or episode.task}: a step has no "
                                   f"{instruction_field!r} nor heuristic instruction; run racer_real.annotate first")
            samples.append(sample_from_observation(step.observation, episode.goal, instruction, step.action,
                                                   bounds, voxel_m))
    return samples


@dataclasses.dataclass(kw_only=True)
class ActorBatch:
    """A padded batch; `valid` marks the real points. Targets are None at inference."""

    points: torch.Tensor  # (B, N, 3) base frame
    colors: torch.Tensor  # (B, N, 3)
    valid: torch.Tensor  # (B, N) bool
    gripper_open: torch.Tensor  # (B,) float 0/1
    gripper_width_m: torch.Tensor  # (B,)
    X_BaseEE: torch.Tensor  # (B, 4, 4)
    texts: list[str]
    target_position: torch.Tensor | None = None  # (B, 3)
    target_quat: torch.Tensor | None = None  # (B, 4) xyzw
    target_gripper_open: torch.Tensor | None = None  # (B,) long
    target_ignore_collision: torch.Tensor | None = None  # (B,) long


def collate(samples: list[ActorSample], max_points: int, generator: torch.Generator | None = None,
            with_targets: bool = True, seed_each: int | None = None) -> ActorBatch:
    """Pad clouds to the largest one; clouds above `max_points` are subsampled (seeded by `generator`,
    or with `seed_each` each by a generator of its own seeded by it: then a sample keeps the same
    points whatever else is in the batch, as inference needs)."""
    clouds = []
    for s in samples:
        pts, col = torch.from_numpy(np.ascontiguousarray(s.points, np.float32)), torch.from_numpy(
            np.ascontiguousarray(s.colors, np.float32))
        if len(pts) > max_points:
            own = torch.Generator().manual_seed(seed_each) if seed_each is not None else generator
            keep = torch.randperm(len(pts), generator=own)[:max_points].sort().values
            pts, col = pts[keep], col[keep]
        clouds.append((pts, col))
    B, N = len(samples), max(len(p) for p, _ in clouds)
    points, colors = torch.zeros(B, N, 3), torch.zeros(B, N, 3)
    valid = torch.zeros(B, N, dtype=torch.bool)
    for i, (p, c) in enumerate(clouds):
        points[i, : len(p)], colors[i, : len(p)], valid[i, : len(p)] = p, c, True
    batch = ActorBatch(
        points=points, colors=colors, valid=valid,
        gripper_open=torch.tensor([float(s.gripper_open) for s in samples]),
        gripper_width_m=torch.tensor([float(s.gripper_width_m) for s in samples]),
        X_BaseEE=torch.from_numpy(np.stack([np.asarray(s.X_BaseEE, np.float32) for s in samples])),
        texts=[s.language for s in samples])
    if with_targets:
        batch.target_position = torch.from_numpy(np.stack([s.target.position for s in samples]).astype(np.float32))
        batch.target_quat = torch.from_numpy(np.stack([s.target.quat_xyzw for s in samples]).astype(np.float32))
        batch.target_gripper_open = torch.tensor([int(s.target.gripper_open) for s in samples])
        batch.target_ignore_collision = torch.tensor([int(s.target.ignore_collision) for s in samples])
    return batch


class ActorDataset(torch.utils.data.Dataset):
    """A list of samples; each item is one `ActorSample` (batch them with `collate`)."""

    def __init__(self, samples: list[ActorSample]):
        if not samples:
            raise DatasetError("the actor needs at least one training sample; is the episode store empty?")
        self.samples = list(samples)

    def __len__(self) -> int:
        return len(self.samples)

    def __getitem__(self, i: int) -> ActorSample:
        return self.samples[i]

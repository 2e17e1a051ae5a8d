"""`ActorConfig`: one frozen config for the RVT-style actor's model, inputs and training recipe.

The YAML files under `training/` load into it (`load_actor_config`); the presets below are the
one registry of model sizes, and every shipped YAML is checked against its preset in the tests.
"""

from __future__ import annotations

import dataclasses
import os

from racer_real.config import load_yaml_file
from racer_real.contracts import SceneBounds
from racer_real.errors import ConfigError, closest_names

#: Axis-aligned orthographic views the renderer knows (RVT's five, plus the ones RVT-2 uses).
VIEW_NAMES = ("top", "front", "back", "left", "right")
LANGUAGE_ENCODERS = ("minilm", "t5")
OPTIMIZERS = ("adamw", "lamb")


# What a two-stage actor's second stage answers when served (ActorPolicy, backend.yaml): the pose
# (RVT-2), or only the position or only the rotation, the other staying stage one's.
STAGE_TWO_ANSWERS = ("pose", "position", "rotation")
REFINER_KEYS = ("stage_two", "stage_two_closed")  # ActorConfig's second stages, in training order


@dataclasses.dataclass(frozen=True, kw_only=True)
class TrainConfig:
    """The training recipe (RVT/RACER: LAMB, warm-up + cosine decay, SE(3) augmentation)."""

    steps: int = 2000  # optimizer steps in total (resume continues up to this count)
    batch_size: int = 8  # per process; the global batch is batch_size * world size under DDP
    optimizer: str = "adamw"  # "adamw" or "lamb" (the paper's choice)
    lr: float = 1e-3  # peak learning rate after warm-up
    weight_decay: float = 1e-4
    warmup_steps: int = 100  # linear warm-up from 0 to lr
    min_lr_ratio: float = 0.01  # the cosine decays to lr * min_lr_ratio at the last step
    grad_clip_norm: float = 1.0  # 0 turns clipping off
    augment: bool = True  # SE(3) augmentation of cloud, proprioception and target together
    augment_xyz_fraction: float = 0.125  # translation up to +/- this fraction of the bounds (RVT: 0.125)
    augment_yaw_deg: float = 45.0  # rotation about +Z through the bounds centre up to +/- this (RVT: 45)
    canonical_half_turn: bool = True  # relabel turned grasps by the experts' half-turn convention (augment.py)
    # Colour jitter of each training sample's cloud (augment.jitter_colours), 0 = none: another camera's
    # white balance and another room's light, which the clean twin never shows.
    colour_brightness: float = 0.0  # colours scaled by U(1 - x, 1 + x)
    colour_saturation: float = 0.0  # saturation scaled by U(1 - x, 1 + x)
    colour_hue_deg: float = 0.0  # hue turned by U(-x, x) degrees
    colour_channel_gain: float = 0.0  # each channel scaled by U(1 - x, 1 + x)
    checkpoint_every: int = 500  # steps between checkpoints (one is always written at the end)
    seed: int = 0

    def __post_init__(self):
        if self.optimizer not in OPTIMIZERS:
            raise ConfigError(f"unknown optimizer {self.optimizer!r}; {closest_names(self.optimizer, OPTIMIZERS)}")
        if self.steps < 1 or self.batch_size < 1 or self.checkpoint_every < 1:
            raise ConfigError("train.steps, train.batch_size and train.checkpoint_every must be >= 1")
        if self.lr <= 0 or not 0 <= self.min_lr_ratio <= 1 or self.warmup_steps < 0:
            raise ConfigError("train.lr must be > 0, train.min_lr_ratio in [0, 1], train.warmup_steps >= 0")
        if not 0 <= self.augment_xyz_fraction < 0.5 or not 0 <= self.augment_yaw_deg <= 180:
            raise ConfigError("train.augment_xyz_fraction must be in [0, 0.5) and augment_yaw_deg in [0, 180]")
        for key in ("colour_brightness", "colour_saturation", "colour_channel_gain"):
            if not 0 <= getattr(self, key) < 1:
                raise ConfigError(f"train.{key} must be in [0, 1) (a scale of U(1 - x, 1 + x)), "
                                  f"got {getattr(self, key)}")
        if not 0 <= self.colour_hue_deg <= 180:
            raise ConfigError(f"train.colour_hue_deg must be in [0, 180], got {self.colour_hue_deg}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class ActorConfig:
    """Model size, input rendering and language encoder of the actor, plus its training recipe."""

    name: str = "tiny"
    views: tuple[str, ...] = ("top", "front", "left")  # virtual orthographic cameras
    image_size_px: int = 64  # square virtual images; also the translation voxel grid per axis
    patch_size_px: int = 8  # ViT patch; image_size_px must be a multiple of it
    width: int = 128  # transformer width (RVT: 512)
    heads: int = 4
    per_view_layers: int = 2  # attention within each view (RVT: 4)
    joint_layers: int = 2  # attention across all views and the language tokens (RVT: 4)
    mlp_ratio: float = 4.0
    dropout: float = 0.0
    decoder_channels: int = 16  # channels of the upsampling heatmap decoder (RVT: 64)
    point_radius_px: int = 0  # splat each point over (2r+1)^2 pixels; needed when pixels are finer than voxels
    rotation_bins: int = 72  # per Euler axis (RVT: 72, i.e. 5 degrees)
    # Bin i centred on -180 + i*5 degrees, so 0 and +-180 (a top-down grasp's roll and pitch) are
    # bin centres (decode.py). False: edge-aligned bins, as checkpoints trained before it was added.
    rotation_bins_centred: bool = False
    # RVT-2's rotation features: pixel-level features where the gripper goes (full-resolution stem
    # features pooled by the heatmap) join the patch tokens, and training pools them at the target
    # location instead of the still-diffuse predicted one. Off reproduces RVT's head exactly.
    local_rotation_features: bool = False
    # Rotation from the object's shape: a window of this many pixels of every rendered view,
    # centred where the gripper goes (the target in training, jittered by a pixel or two; the
    # predicted heatmap's peak at inference), runs through a small strided CNN whose flattened
    # map joins the rotation head. The yaw of a fruit or a shelf is a shape spanning ~10 px that
    # neither the 3-px stem nor the pooled 8-px patch tokens keep. 0 turns it off (RVT's head).
    rotation_crop_px: int = 0
    # Language into the per-view layers (FiLM): the masked mean of the language tokens scales and
    # shifts every view's tokens before each per-view block, so the views attend within the
    # object the goal names before the joint layers see the text. Zero-initialised (starts as
    # the plain MVT); off reproduces RVT's per-view layers exactly.
    language_film: bool = False
    heatmap_sigma_px: float = 1.5  # Gaussian translation target (RVT: 1.5)
    language_encoder: str = "minilm"  # "minilm" (packaged all-MiniLM-L6-v2) or "t5" (local checkpoint)
    language_model_path: str = ""  # T5 only: local folder with config.json, weights and tokenizer
    max_language_tokens: int = 77  # longer instructions are truncated (RVT: 77)
    max_points: int = 8192  # clouds with more points are randomly subsampled
    voxel_m: float = 0.01  # Open3D voxel size for the cloud
    bounds_lower: tuple[float, float, float] = SceneBounds().lower
    bounds_upper: tuple[float, float, float] = SceneBounds().upper
    train: TrainConfig = dataclasses.field(default_factory=TrainConfig)
    # RVT-2's coarse-to-fine second stage: a model of its own that sees the cloud again, at its own
    # voxel size, inside its own bounds placed around this stage's predicted position (so its
    # bounds are relative to that position and contain the origin). Its heatmap refines the
    # position and its rotation replaces this stage's; gripper and collision stay this stage's,
    # which sees the whole scene. Trained after this stage, on crops around the labelled position
    # (its SE(3) augmentation stands in for the first stage's error). None: one stage, as RVT.
    stage_two: ActorConfig | None = None
    # Stage two only, > 0: that stage trains on, and when served refines, only the steps whose target
    # (stage one's answer, when served) lies more than this far across the table (x, y) from an open
    # gripper: the approaches to the next object to grasp, whose shape sets the grasp's yaw (a
    # lemon's, a banana's, a juice box's). Among every step they are a few percent of stage two's
    # samples, and its rotation stayed at chance on them after 3000 steps; carrying an object, the
    # yaw is the grasp's, which stage one keeps better (docs/training.md). 0: every step (RVT-2).
    refine_open_approaches_m: float = 0.0
    # ... and of those only the ones whose target's approach axis (+Z of the gripper) lies within this
    # many degrees of straight down: the top-down grasps, whose yaw the object's outline sets. A
    # drawer handle's side grasp follows the cabinet, which stage one sees whole (its first approach:
    # 1.9 degrees off from stage one, 6.5 from such a stage two). 180: any.
    refine_max_tilt_deg: float = 180.0
    # Stage two only, with refine_open_approaches_m: also the closed gripper's moves (within
    # refine_max_tilt_deg): the carries to the tray or shelf and the button presses, where stage
    # one's 1.4 cm pixels left two thirds of the closed-loop stalls 1-3 cm off. Their position
    # only: the grasp set the yaw, and stage one keeps it (0.2-1.9 degrees at the fruit's carry).
    # Measured in the real domain: buttons 12 -> 18 of 20, but fruit 7 -> 4 and shelf 8 -> 3 (the
    # shared stage two's approach yaw got worse; docs/training.md).
    refine_closed_moves: bool = False
    # A refiner's only (stage_two, stage_two_closed), with refine_closed_moves, > 0: only the closed
    # moves whose fingers stand closer than this: an empty gripper's presses (its width 0-2 mm), not
    # the carries of a held object (a drawer handle 12 mm, fruit 32-59, shelf items 44-50). 0: every
    # closed move.
    refine_closed_below_width_m: float = 0.0
    # A second refiner beside stage_two, of the same form, for the closed gripper's moves: each closed
    # move its own keys pick (refine_closed_moves, refine_closed_below_width_m) is its, every other
    # step stays stage_two's. One stage two refining both approaches and presses lost the approaches'
    # yaw (docs/training.md); two keep each to its own crops. None: stage_two refines alone.
    stage_two_closed: ActorConfig | None = None

    def __post_init__(self):
        if not self.views or len(set(self.views)) != len(self.views):
            raise ConfigError(f"views must be a non-empty list of distinct names, got {self.views}")
        for v in self.views:
            if v not in VIEW_NAMES:
                raise ConfigError(f"unknown view {v!r}; {closest_names(v, VIEW_NAMES)}")
        if self.image_size_px % self.patch_size_px:
            raise ConfigError(f"image_size_px {self.image_size_px} must be a multiple of "
                              f"patch_size_px {self.patch_size_px}")
        if self.width % self.heads:
            raise ConfigError(f"width {self.width} must be divisible by heads {self.heads}")
        if self.language_encoder not in LANGUAGE_ENCODERS:
            raise ConfigError(f"unknown language_encoder {self.language_encoder!r}; "
                              f"{closest_names(self.language_encoder, LANGUAGE_ENCODERS)}")
        if 360 % self.rotation_bins:
            raise ConfigError(f"rotation_bins must divide 360, got {self.rotation_bins}")
        if min(self.per_view_layers, self.joint_layers) < 0 or self.per_view_layers + self.joint_layers == 0:
            raise ConfigError("per_view_layers and joint_layers must be >= 0 and not both 0")
        if self.rotation_crop_px < 0 or self.rotation_crop_px % 4 or self.rotation_crop_px > self.image_size_px:
            raise ConfigError(f"rotation_crop_px must be 0 or a multiple of 4 up to image_size_px "
                              f"({self.image_size_px}), got {self.rotation_crop_px}")
        if self.point_radius_px < 0 or self.max_points < 1 or self.voxel_m < 0:
            raise ConfigError("point_radius_px and voxel_m must be >= 0, max_points >= 1")
        SceneBounds(lower=self.bounds_lower, upper=self.bounds_upper)  # raises if inverted
        if self.refine_open_approaches_m < 0:
            raise ConfigError(f"refine_open_approaches_m must be >= 0 metres (0 = every step), "
                              f"got {self.refine_open_approaches_m}")
        if not 0 <= self.refine_max_tilt_deg <= 180:
            raise ConfigError(f"refine_max_tilt_deg must be in [0, 180] degrees (180 = any), "
                              f"got {self.refine_max_tilt_deg}")
        if self.refine_closed_below_width_m < 0:
            raise ConfigError(f"refine_closed_below_width_m must be >= 0 metres (0 = any width), "
                              f"got {self.refine_closed_below_width_m}")
        refines = (self.refine_open_approaches_m > 0 or self.refine_max_tilt_deg < 180 or self.refine_closed_moves
                   or self.refine_closed_below_width_m > 0)
        if refines and (self.stage_two is not None or self.stage_two_closed is not None):
            raise ConfigError("refine_open_approaches_m, refine_max_tilt_deg, refine_closed_moves and "
                              "refine_closed_below_width_m are keys of stage_two or stage_two_closed (what a "
                              "refiner refines), not of the first stage: move them under stage_two")
        if self.refine_closed_moves and self.refine_open_approaches_m <= 0:
            raise ConfigError("refine_closed_moves adds the closed gripper's moves to refine_open_approaches_m's "
                              "approaches; with refine_open_approaches_m 0 stage two refines every step already")
        if self.refine_closed_below_width_m > 0 and not self.refine_closed_moves:
            raise ConfigError("refine_closed_below_width_m picks among the closed moves refine_closed_moves adds: "
                              "set refine_closed_moves: true beside it")
        for key, stage in self.refiners().items():
            if stage.stage_two is not None or stage.stage_two_closed is not None:
                raise ConfigError(f"{key} cannot have refiners of its own: two stages at most")
            if not all(lo < 0 < hi for lo, hi in zip(stage.bounds_lower, stage.bounds_upper)):
                raise ConfigError(f"{key} bounds are relative to the first stage's position and must contain "
                                  f"the origin, got {stage.bounds_lower} .. {stage.bounds_upper}")

    @property
    def bounds(self) -> SceneBounds:
        return SceneBounds(lower=self.bounds_lower, upper=self.bounds_upper)

    @property
    def patches_per_side(self) -> int:
        return self.image_size_px // self.patch_size_px

    @property
    def total_steps(self) -> int:
        """Training steps of every stage (each refiner trains after stage one, on the same count)."""
        return self.train.steps + sum(stage.train.steps for stage in self.refiners().values())

    def refiners(self) -> dict[str, ActorConfig]:
        """The second stages by key, in training order: stage_two, then stage_two_closed."""
        return {key: stage for key in REFINER_KEYS if (stage := getattr(self, key)) is not None}


PRESETS: dict[str, ActorConfig] = {
    # Trains on 2 CPU cores: 3 views at 64 px (1.4 cm pixels over the 0.9 m cube), 2 + 2 layers.
    "tiny": ActorConfig(
        name="tiny", views=("top", "front", "left"), image_size_px=64, patch_size_px=8, width=128, heads=4,
        per_view_layers=2, joint_layers=2, decoder_channels=16, point_radius_px=0, max_points=6000,
        rotation_bins_centred=True,
        train=TrainConfig(steps=3000, batch_size=8, optimizer="adamw", lr=1e-3, warmup_steps=100)),
    # RVT's MVT: 5 views of 220 px, patch 11, width 512, 4 + 4 layers, 8 heads, decoder 64 channels;
    # RACER's recipe: LAMB, lr 1.5e-3, batch 48 (here per GPU: 6 x 8 GPUs).
    "paper": ActorConfig(
        name="paper", views=("top", "front", "back", "left", "right"), image_size_px=220, patch_size_px=11,
        width=512, heads=8, per_view_layers=4, joint_layers=4, dropout=0.1, decoder_channels=64,
        point_radius_px=1, max_points=16384, voxel_m=0.005, rotation_bins_centred=True,
        train=TrainConfig(steps=100_000, batch_size=6, optimizer="lamb", lr=1.5e-3, warmup_steps=2000,
                          weight_decay=1e-4, checkpoint_every=2000)),
}


def actor_preset(name: str) -> ActorConfig:
    if name not in PRESETS:
        raise ConfigError(f"unknown actor preset {name!r}; {closest_names(name, list(PRESETS))}")
    return PRESETS[name]


def load_actor_config(path: str | os.PathLike, overrides: dict | None = None) -> ActorConfig:
    """Load a `training/actor_*.yaml` recipe (unknown keys are errors that name the key)."""
    return load_yaml_file(ActorConfig, path, overrides)

"""Supervisor configs: model size, LoRA, training recipe. YAML files under training/ load into them."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from racer_real.config import load_yaml_file
from racer_real.errors import ConfigError, closest_names

ARCHITECTURES = ("tiny_llava", "llava_next")
VARIANTS = ("rich", "simple", "rich_no_failure_analysis")
IMAGE_INPUTS = ("current", "stacked", "change", "scene_then_change")


@dataclasses.dataclass(frozen=True, kw_only=True)
class TinyLlavaConfig:
    """A small LlavaForConditionalGeneration built from configs alone (3.3M params by default)."""

    image_size: int = 224  # square input; the front image is resized, not cropped, so no object falls off
    patch_size: int = 16  # 224 / 16 = 14 x 14 = 196 image tokens
    vision_hidden: int = 128
    vision_layers: int = 2
    vision_heads: int = 4
    text_hidden: int = 256
    text_layers: int = 4
    text_heads: int = 4
    text_intermediate: int = 688  # ~ 8/3 x hidden, Llama's SwiGLU ratio
    max_positions: int = 1024  # image tokens + prompt + reply must fit
    vocab_size: int = 1024  # target size for the byte-level BPE; a small corpus yields fewer tokens
    # What the tower reads (IMAGE_INPUTS): the front image; or also the step before's, "stacked" on it as 3
    # more channels; or only the "change" from it (current minus before): a wreck is a change (a can that
    # stood now lies), which one image of a scene never seen did not show a tower trained from scratch; or
    # "scene_then_change": the change, but on a first step (no step before) the image itself, where the
    # side of the goal's object is to be read (a zero change shows nothing).
    image_input: str = "current"

    def __post_init__(self):
        if self.image_size % self.patch_size:
            raise ConfigError(f"image_size {self.image_size} must be a multiple of patch_size {self.patch_size}")
        if self.vision_hidden % self.vision_heads or self.text_hidden % self.text_heads:
            raise ConfigError("hidden sizes must be multiples of their head counts")
        if self.vocab_size < 300:
            raise ConfigError(f"vocab_size {self.vocab_size} is below the 256 byte tokens plus specials; use >= 300")
        if self.image_input not in IMAGE_INPUTS:
            raise ConfigError(f"tiny.image_input must be one of {IMAGE_INPUTS}, got {self.image_input!r}; "
                              f"{closest_names(self.image_input, IMAGE_INPUTS)}")
        if self.max_positions <= self.num_image_tokens:
            raise ConfigError(f"max_positions {self.max_positions} leaves no room after {self.num_image_tokens} "
                              "image tokens")

    @property
    def num_image_tokens(self) -> int:
        return (self.image_size // self.patch_size) ** 2


@dataclasses.dataclass(frozen=True, kw_only=True)
class LoraSettings:
    enabled: bool = False
    r: int = 128  # the paper's rank and alpha
    alpha: int = 256
    dropout: float = 0.05
    # A regex on the full module name: plain "q_proj"/"v_proj" would also match the CLIP tower.
    target_regex: str = r".*language_model.*\.(q_proj|k_proj|v_proj|o_proj|gate_proj|up_proj|down_proj)"
    train_projector: bool = True  # the vision-to-text projector is trained in full, as in LLaVA fine-tuning
    merge_on_save: bool = True  # the final checkpoint is a plain model (merge_and_unload)

    def __post_init__(self):
        if self.r <= 0 or self.alpha <= 0:
            raise ConfigError(f"LoRA r and alpha must be positive, got r={self.r} alpha={self.alpha}")
        if not 0 <= self.dropout < 1:
            raise ConfigError(f"LoRA dropout must lie in [0, 1), got {self.dropout}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class TrainSettings:
    variant: str = "rich"  # which instruction field the targets use (the paper's ablations)
    epochs: int = 2
    max_steps: int = 0  # 0: run all epochs; otherwise stop after this many optimiser steps
    batch_size: int = 4
    lr: float = 1e-3  # from-scratch tiny model; the paper fine-tunes at 2e-5
    weight_decay: float = 0.0
    warmup_steps: int = 20
    grad_clip: float = 1.0
    checkpoint_every: int = 200  # optimiser steps between checkpoints
    keep_checkpoints: int = 2
    seed: int = 0
    max_new_tokens: int = 96  # generation budget for the reply
    # Modality dropout: the share of training samples shown another sample's image of the same task,
    # so that the language model learns how far its image can be trusted against its text.
    image_mismatch_fraction: float = 0.0
    # torch intra-op threads while training; 0 keeps torch's default. On a CPU shared with other
    # jobs, 1 thread ran a tiny-model step 15x faster than 2 here (OpenMP threads spin-wait).
    torch_threads: int = 0

    def __post_init__(self):
        if self.variant not in VARIANTS:
            raise ConfigError(f"unknown instruction variant {self.variant!r}; {closest_names(self.variant, VARIANTS)}")
        if self.epochs <= 0 or self.batch_size <= 0 or self.lr <= 0:
            raise ConfigError("epochs, batch_size and lr must be positive")
        if self.torch_threads < 0:
            raise ConfigError(f"torch_threads must be >= 0 (0 = torch's default), got {self.torch_threads}")
        if self.max_steps < 0 or self.checkpoint_every <= 0 or self.keep_checkpoints <= 0:
            raise ConfigError("max_steps must be >= 0, checkpoint_every and keep_checkpoints > 0")
        if not 0 <= self.image_mismatch_fraction < 1:
            raise ConfigError(f"image_mismatch_fraction must lie in [0, 1), got {self.image_mismatch_fraction}")


VISION_TARGETS = ("directions", "goal_directions", "first_directions", "gripper", "ruin")
DIRECTION_TARGETS = ("directions", "goal_directions", "first_directions")  # one head kind at most
VISION_KEEP_BY = ("auto", "ruin_ranking", "ruin_ranking_and_directions")


@dataclasses.dataclass(frozen=True, kw_only=True)
class VisionPretrainSettings:
    """A first stage for a tower trained from scratch: it learns to read, from the mean of its patch
    features, the next instruction's directions and gripper action (and, with "ruin" among the targets,
    whether the scene is beyond recovery), on the training samples' images. Trained jointly from random
    weights, the tiny supervisor learned to ignore its image."""

    epochs: int = 0  # 0: no pre-training; else the most epochs, the best on held-out families is kept
    batch_size: int = 32
    lr: float = 1e-3
    weight_decay: float = 0.01
    validation_fraction: float = 0.1  # episode families of the training samples kept out to pick the epoch
    freeze: bool = False  # keep the tower fixed while the language model trains (fine-tunes included)
    # What the head reads: "directions" and "gripper" of the next instruction, "ruin" a catastrophic step
    # (the one thing the text cannot tell); "goal_directions" the directions with one head per training
    # goal (which way to go depends on what the goal names as well as on the scene); "first_directions"
    # those heads on first steps alone (where the goal's object lies: nothing has happened yet).
    targets: tuple[str, ...] = ("directions", "gripper")
    # The epoch kept: "auto" reads held-out directions best, or without them tells ruined scenes from the
    # rest best at the head's own threshold (balanced accuracy); "ruin_ranking" ranks held-out wrecks above
    # the other steps best (AUC), what a help bias later thresholds; "ruin_ranking_and_directions" the mean of
    # that AUC and the held-out directions (a tower that must do both, as first_directions beside ruin).
    keep_by: str = "auto"
    seed: int = 0

    def __post_init__(self):
        unknown = set(self.targets) - set(VISION_TARGETS)
        if not self.targets or unknown or len(set(self.targets)) != len(self.targets):
            raise ConfigError(f"vision_pretrain.targets must be distinct names from {VISION_TARGETS}, "
                              f"got {list(self.targets)}")
        if len(set(self.targets) & set(DIRECTION_TARGETS)) > 1:
            raise ConfigError(f"vision_pretrain.targets: choose one of {', '.join(DIRECTION_TARGETS)}")
        if self.keep_by not in VISION_KEEP_BY:
            raise ConfigError(f"vision_pretrain.keep_by must be one of {VISION_KEEP_BY}, got {self.keep_by!r}")
        if self.keep_by.startswith("ruin_ranking") and "ruin" not in self.targets:
            raise ConfigError(f"vision_pretrain.keep_by {self.keep_by} needs 'ruin' among the targets")
        if self.keep_by == "ruin_ranking_and_directions" and not set(self.targets) & set(DIRECTION_TARGETS):
            raise ConfigError("vision_pretrain.keep_by ruin_ranking_and_directions needs one of "
                              f"{', '.join(DIRECTION_TARGETS)} among the targets")
        if self.epochs < 0 or self.batch_size <= 0 or self.lr <= 0 or self.weight_decay < 0:
            raise ConfigError("vision_pretrain: epochs must be >= 0, batch_size and lr > 0, weight_decay >= 0")
        if not 0 <= self.validation_fraction < 1:
            raise ConfigError(f"vision_pretrain.validation_fraction must lie in [0, 1), got {self.validation_fraction}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class SupervisorConfig:
    architecture: str = "tiny_llava"  # "tiny_llava" (built from configs) or "llava_next" (loaded from disk)
    pretrained_dir: str = ""  # local checkpoint directory; required for llava_next and for LoRA
    tiny: TinyLlavaConfig = TinyLlavaConfig()
    lora: LoraSettings = LoraSettings()
    train: TrainSettings = TrainSettings()
    vision_pretrain: VisionPretrainSettings = VisionPretrainSettings()
    system_prompt: str = ""  # optional system message when the tokenizer's chat template takes one
    torch_dtype: str = "float32"  # "bfloat16" for the paper model on a GPU

    def __post_init__(self):
        if self.architecture not in ARCHITECTURES:
            raise ConfigError(f"unknown supervisor architecture {self.architecture!r}; "
                              f"{closest_names(self.architecture, ARCHITECTURES)}")
        if self.architecture == "llava_next" and not self.pretrained_dir:
            raise ConfigError("architecture llava_next needs pretrained_dir: a local directory holding a "
                              "LLaVA-NeXT checkpoint (e.g. llama3-llava-next-8b saved with save_pretrained)")
        if self.lora.enabled and not self.pretrained_dir:
            raise ConfigError("LoRA fine-tunes a pretrained model: set pretrained_dir, or disable lora to train "
                              "the tiny model from scratch")
        if self.vision_pretrain.epochs and self.pretrained_dir:
            raise ConfigError("vision_pretrain is for a tower trained from scratch; a pretrained_dir model brings "
                              "its own: set vision_pretrain.epochs to 0")
        if "first_directions" in self.vision_pretrain.targets and self.tiny.image_input == "change":
            raise ConfigError("vision_pretrain.targets first_directions reads first steps, whose change is zero: "
                              "set tiny.image_input to scene_then_change (or current, stacked)")
        if self.torch_dtype not in ("float32", "bfloat16", "float16"):
            raise ConfigError(f"torch_dtype must be float32, bfloat16 or float16, got {self.torch_dtype!r}")


def load_supervisor_config(path: str | Path, overrides: dict | None = None) -> SupervisorConfig:
    return load_yaml_file(SupervisorConfig, path, overrides)

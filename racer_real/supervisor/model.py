"""The supervisor's network: a tiny LLaVA built from configs, or LLaVA-NeXT from a local directory.

Both are stock `transformers` classes, so `generate()`, `save_pretrained` and `peft` work on them
unchanged. Image processors are the `...ImageProcessorPil` classes: the default ones want
torchvision, which does not load beside the CPU torch build here.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from pathlib import Path

import torch
from transformers import (
    AutoTokenizer,
    CLIPImageProcessorPil,
    CLIPVisionConfig,
    LlamaConfig,
    LlavaConfig,
    LlavaForConditionalGeneration,
    LlavaNextForConditionalGeneration,
    LlavaNextImageProcessorPil,
    LlavaNextProcessor,
    LlavaProcessor,
    PreTrainedModel,
)

from racer_real.errors import ConfigError
from racer_real.supervisor.encoding import processed_pixels, with_frames_before
from racer_real.supervisor.config import LoraSettings, SupervisorConfig, TinyLlavaConfig

logger = logging.getLogger(__name__)

# CLIP's "default" feature strategy drops the CLS token: the processor must then add one image
# token fewer than the tower outputs, i.e. num_additional_image_tokens = 1 (0 for SigLIP "full").
_CLIP_ADDITIONAL_TOKENS = 1
_RGB = 3
_CLIP_MEAN = (0.48145466, 0.4578275, 0.40821073)
_CLIP_STD = (0.26862954, 0.26130258, 0.27577711)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SupervisorModel:
    """A network with the processor that turns (image, text) into its inputs."""

    model: PreTrainedModel
    processor: LlavaProcessor | LlavaNextProcessor

    @property
    def tokenizer(self):
        return self.processor.tokenizer

    @property
    def image_input(self) -> str:
        """What the tower reads (TinyLlavaConfig.image_input), as saved with the weights."""
        return getattr(self.model.config, "image_input", "current")

    @property
    def reads_frame_before(self) -> bool:
        return self.image_input != "current"

    def tower_pixels(self, images, previous_images=None) -> torch.Tensor:
        """The tower's input for a batch of front images and the frames before them (None, or None for one:
        a first step, where nothing has changed yet and the image stands for its own before)."""
        image_processor = self.processor.image_processor
        return with_frames_before(image_processor, processed_pixels(image_processor, images), images,
                                  previous_images or [None] * len(images), self.image_input)


def build_tiny_llava(cfg: TinyLlavaConfig, tokenizer) -> SupervisorModel:
    """A random-initialised LlavaForConditionalGeneration sized by `cfg` for `tokenizer`."""
    image_token_id = tokenizer.convert_tokens_to_ids("<image>")
    if image_token_id is None or image_token_id == tokenizer.unk_token_id:
        raise ConfigError("the tokenizer has no <image> token: train it with racer_real.supervisor.tokenizer")
    vision = CLIPVisionConfig(hidden_size=cfg.vision_hidden, intermediate_size=4 * cfg.vision_hidden,
                              num_hidden_layers=cfg.vision_layers, num_attention_heads=cfg.vision_heads,
                              image_size=cfg.image_size, patch_size=cfg.patch_size, projection_dim=cfg.vision_hidden,
                              num_channels=2 * _RGB if cfg.image_input == "stacked" else _RGB)
    text = LlamaConfig(hidden_size=cfg.text_hidden, intermediate_size=cfg.text_intermediate,
                       num_hidden_layers=cfg.text_layers, num_attention_heads=cfg.text_heads,
                       num_key_value_heads=cfg.text_heads, vocab_size=len(tokenizer),
                       max_position_embeddings=cfg.max_positions, bos_token_id=tokenizer.bos_token_id,
                       eos_token_id=tokenizer.eos_token_id, pad_token_id=tokenizer.pad_token_id,
                       tie_word_embeddings=True)
    config = LlavaConfig(vision_config=vision, text_config=text, image_token_id=image_token_id,
                         vision_feature_select_strategy="default", vision_feature_layer=-1,
                         projector_hidden_act="gelu", image_input=cfg.image_input)
    model = LlavaForConditionalGeneration(config)
    _set_generation_ids(model, tokenizer)
    image_processor = CLIPImageProcessorPil(size={"height": cfg.image_size, "width": cfg.image_size},
                                            do_center_crop=False, image_mean=_CLIP_MEAN, image_std=_CLIP_STD)
    processor = LlavaProcessor(image_processor=image_processor, tokenizer=tokenizer, patch_size=cfg.patch_size,
                               vision_feature_select_strategy="default",
                               num_additional_image_tokens=_CLIP_ADDITIONAL_TOKENS,
                               chat_template=tokenizer.chat_template)
    return SupervisorModel(model=model, processor=processor)


def load_pretrained(directory: str | Path, architecture: str, torch_dtype: str = "float32") -> SupervisorModel:
    """Load a model + processor saved with save_pretrained (ours, or a LLaVA-NeXT checkpoint)."""
    directory = Path(directory)
    if not (directory / "config.json").is_file():
        raise ConfigError(f"{directory} holds no config.json: point it at a directory written by save_pretrained")
    dtype = getattr(torch, torch_dtype)
    if architecture == "tiny_llava":
        model_cls, processor_cls, image_cls = LlavaForConditionalGeneration, LlavaProcessor, CLIPImageProcessorPil
    elif architecture == "llava_next":
        model_cls, processor_cls, image_cls = (LlavaNextForConditionalGeneration, LlavaNextProcessor,
                                               LlavaNextImageProcessorPil)
    else:
        raise ConfigError(f"unknown supervisor architecture {architecture!r}")
    model = model_cls.from_pretrained(directory, dtype=dtype)
    tokenizer = AutoTokenizer.from_pretrained(directory)
    image_processor = image_cls.from_pretrained(directory)
    vision_strategy = getattr(model.config, "vision_feature_select_strategy", "default")
    extra = _processor_settings(directory)
    processor = processor_cls(
        image_processor=image_processor, tokenizer=tokenizer,
        patch_size=extra.get("patch_size", model.config.vision_config.patch_size),
        vision_feature_select_strategy=extra.get("vision_feature_select_strategy", vision_strategy),
        num_additional_image_tokens=extra.get(
            "num_additional_image_tokens", _CLIP_ADDITIONAL_TOKENS if vision_strategy == "default" else 0),
        chat_template=tokenizer.chat_template)
    _set_generation_ids(model, tokenizer)
    return SupervisorModel(model=model, processor=processor)


def build_model(config: SupervisorConfig, tokenizer=None) -> SupervisorModel:
    """The network a config asks for: loaded from `pretrained_dir` when set, else a fresh tiny one."""
    if config.pretrained_dir:
        loaded = load_pretrained(config.pretrained_dir, config.architecture, config.torch_dtype)
    else:
        if tokenizer is None:
            raise ConfigError("a fresh tiny supervisor needs a tokenizer trained on the instruction corpus")
        loaded = build_tiny_llava(config.tiny, tokenizer)
    if config.lora.enabled:
        loaded = dataclasses.replace(loaded, model=attach_lora(loaded.model, config.lora))
    return loaded


def attach_lora(model: PreTrainedModel, lora: LoraSettings):
    """Wrap `model` in a peft LoRA model on the language model's projections only."""
    from peft import LoraConfig, get_peft_model

    modules_to_save = ["multi_modal_projector"] if lora.train_projector else None
    peft_config = LoraConfig(r=lora.r, lora_alpha=lora.alpha, lora_dropout=lora.dropout,
                             target_modules=lora.target_regex, modules_to_save=modules_to_save, bias="none")
    peft_model = get_peft_model(model, peft_config)
    trainable, total = count_parameters(peft_model, trainable_only=True), count_parameters(peft_model)
    logger.info("LoRA r=%d alpha=%d: %d of %d parameters trainable", lora.r, lora.alpha, trainable, total)
    return peft_model


def count_parameters(model: torch.nn.Module, trainable_only: bool = False) -> int:
    return sum(p.numel() for p in model.parameters() if p.requires_grad or not trainable_only)


def _processor_settings(directory: Path) -> dict:
    """Processor fields saved beside the model (processor_config.json), if any."""
    path = directory / "processor_config.json"
    if not path.is_file():
        return {}
    data = json.loads(path.read_text())
    return data.get("processor", data) if isinstance(data, dict) else {}


def _set_generation_ids(model: PreTrainedModel, tokenizer) -> None:
    """generate() needs pad and eos ids; a tokenizer without a pad token pads with eos."""
    gen = model.generation_config
    gen.eos_token_id = tokenizer.eos_token_id
    gen.pad_token_id = tokenizer.pad_token_id if tokenizer.pad_token_id is not None else tokenizer.eos_token_id
    gen.bos_token_id = tokenizer.bos_token_id

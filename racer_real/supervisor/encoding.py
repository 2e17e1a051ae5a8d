"""(image, prompt[, target]) -> model tensors, shared by training and inference.

The prompt goes through the processor (which expands `<image>` into the right number of image
tokens) after the tokenizer's chat template; the target is tokenized on its own and appended,
so training sees exactly the prompt tokens that `generate()` will see.
"""

from __future__ import annotations

import numpy as np
import torch
from PIL import Image

IGNORE_INDEX = -100  # label value the loss skips (prompt, image and padding tokens)


def chat_prompt(tokenizer, prompt: str, system_prompt: str = "") -> str:
    """The prompt wrapped in the tokenizer's chat template, ending where the reply starts."""
    messages = [{"role": "system", "content": system_prompt}] if system_prompt else []
    messages.append({"role": "user", "content": prompt})
    return tokenizer.apply_chat_template(messages, tokenize=False, add_generation_prompt=True)


def encode_prompt(processor, image: np.ndarray, prompt: str, system_prompt: str = "",
                  previous_image: np.ndarray | None = None, image_input: str = "current") -> dict[str, torch.Tensor]:
    """Model inputs for generation: input_ids, attention_mask, pixel_values (and image_sizes). A tower whose
    `image_input` (SupervisorModel.image_input) is not "current" also reads `previous_image` (None on a first
    step: the image stands for its own before)."""
    text = chat_prompt(processor.tokenizer, prompt, system_prompt)
    enc = dict(processor(images=[_pil(image)], text=[text], return_tensors="pt", add_special_tokens=False))
    enc["pixel_values"] = with_frames_before(processor.image_processor, enc["pixel_values"], [image],
                                             [previous_image], image_input)
    return enc


def processed_pixels(image_processor, images) -> torch.Tensor:
    """(B, 3, H, W) pixel values of the images, resized and normalised by the processor."""
    return image_processor(images=[_pil(i) for i in images], return_tensors="pt")["pixel_values"]


def with_frames_before(image_processor, current: torch.Tensor, images, previous_images,
                       image_input: str) -> torch.Tensor:
    """The tower's input from the images' processed pixels `current`: those alone ("current"), the frames
    before's channels then theirs ("stacked"), or theirs minus the frames before's ("change"); a None
    frame before is the image itself (nothing changed yet), whose pixels are not computed again. For
    "scene_then_change" a first step (a None frame before) shows its image itself instead of no change."""
    if image_input == "current":
        return current
    if all(p is None for p in previous_images):
        before = current
    else:
        before = processed_pixels(image_processor, [i if p is None else p
                                                    for i, p in zip(images, previous_images, strict=True)])
    if image_input == "stacked":
        return torch.cat([before, current], dim=1)
    change = current - before
    if image_input == "scene_then_change":
        first = torch.tensor([p is None for p in previous_images])
        change[first] = current[first]
    return change


def _pil(image: np.ndarray) -> Image.Image:
    return Image.fromarray(np.asarray(image, dtype=np.uint8))


def encode_example(processor, image: np.ndarray, prompt: str, target: str, system_prompt: str = "",
                   previous_image: np.ndarray | None = None, image_input: str = "current") -> dict[str, torch.Tensor]:
    """Inputs + labels for one training example (labels only on the reply and its end token)."""
    enc = encode_prompt(processor, image, prompt, system_prompt, previous_image, image_input)
    tokenizer = processor.tokenizer
    reply = tokenizer(" " + target, add_special_tokens=False, return_tensors="pt")["input_ids"][0]
    reply = torch.cat([reply, torch.tensor([tokenizer.eos_token_id])])
    prompt_ids = enc["input_ids"][0]
    enc["input_ids"] = torch.cat([prompt_ids, reply])[None]
    enc["attention_mask"] = torch.ones_like(enc["input_ids"])
    enc["labels"] = torch.cat([torch.full_like(prompt_ids, IGNORE_INDEX), reply])[None]
    return enc


def collate(examples: list[dict[str, torch.Tensor]], pad_token_id: int) -> dict[str, torch.Tensor]:
    """Right-pad a list of single-example encodings into one batch."""
    length = max(e["input_ids"].shape[1] for e in examples)
    batch = {"input_ids": torch.full((len(examples), length), pad_token_id, dtype=torch.long),
             "attention_mask": torch.zeros((len(examples), length), dtype=torch.long),
             "labels": torch.full((len(examples), length), IGNORE_INDEX, dtype=torch.long)}
    for row, e in enumerate(examples):
        n = e["input_ids"].shape[1]
        batch["input_ids"][row, :n] = e["input_ids"][0]
        batch["attention_mask"][row, :n] = e["attention_mask"][0]
        batch["labels"][row, :n] = e["labels"][0]
    shapes = {tuple(e["pixel_values"].shape[1:]) for e in examples}
    if len(shapes) != 1:
        raise ValueError(f"images in one batch give differently shaped pixel_values {sorted(shapes)}; "
                         "resize the images to one size when building the samples")
    batch["pixel_values"] = torch.cat([e["pixel_values"] for e in examples])  # (B, ...) as the processor made it
    if "image_sizes" in examples[0]:
        batch["image_sizes"] = torch.cat([e["image_sizes"] for e in examples])
    return batch

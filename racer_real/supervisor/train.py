"""Training the supervisor: full training of the tiny model or LoRA fine-tuning, with checkpoints.

`train_supervisor(config, samples, out_dir)` is a plain function: the `train` command and the
tests call it alike. Checkpoints go to `out_dir/checkpoint-NNNNNN/` (model or adapter,
processor, optimiser and scheduler state), each written to a temporary folder and renamed, so a
killed run resumes from the last complete one. The finished model is saved in `out_dir` itself,
where `Supervisor.from_pretrained(out_dir)` reads it.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import shutil
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
import yaml

from racer_real.cli import progress_bar
from racer_real.config import atomic_write_text, to_plain
from racer_real.errors import ConfigError
from racer_real.supervisor.config import SupervisorConfig
from racer_real.supervisor.data import SupervisorSample, corpus
from racer_real.supervisor.encoding import collate, encode_example
from racer_real.supervisor.model import SupervisorModel, build_model, load_pretrained
from racer_real.supervisor.tokenizer import train_tokenizer
from racer_real.supervisor.vision_pretrain import freeze_vision_tower, pretrain_vision_tower

logger = logging.getLogger(__name__)

CONFIG_FILE = "supervisor.yaml"
STATE_FILE = "trainer_state.pt"
VISION_FILE = "vision_pretrain.json"
_CHECKPOINT_PREFIX = "checkpoint-"


@dataclasses.dataclass(frozen=True, kw_only=True)
class TrainResult:
    out_dir: Path
    steps: int  # optimiser steps done in total (including those before a resume)
    resumed_from_step: int
    losses: tuple[float, ...]  # per step of this run
    seconds: float
    trainable_parameters: int
    vision_pretrain: dict  # the tower's pre-training summary (best epoch, held-out scores); {} without one


def train_supervisor(config: SupervisorConfig, samples: Sequence[SupervisorSample], out_dir: str | os.PathLike, *,
                     resume: bool = True, progress: bool = True,
                     vision_extra: Sequence[SupervisorSample] = ()) -> TrainResult:
    """Train on `samples` and save the result in `out_dir`; `vision_extra` (e.g. another store's wrecks)
    joins the vision tower's pre-training only."""
    threads = torch.get_num_threads()
    if config.train.torch_threads:
        torch.set_num_threads(config.train.torch_threads)
    try:
        return _train(config, samples, out_dir, resume, progress, vision_extra)
    finally:
        torch.set_num_threads(threads)


def _train(config: SupervisorConfig, samples: Sequence[SupervisorSample], out_dir: str | os.PathLike,
           resume: bool, progress: bool, vision_extra: Sequence[SupervisorSample] = ()) -> TrainResult:
    samples = list(samples)
    if not samples:
        raise ConfigError("no training samples: annotate the episode store first (python -m racer_real.annotate)")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    settings = config.train
    torch.manual_seed(settings.seed)

    checkpoint = latest_checkpoint(out_dir) if resume else None
    supervisor = _model_for(config, samples, checkpoint)
    vision = _vision_stage(config, [*samples, *vision_extra], supervisor, out_dir, fresh=checkpoint is None,
                           progress=progress)
    model, processor = supervisor.model, supervisor.processor
    params = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.AdamW(params, lr=settings.lr, weight_decay=settings.weight_decay)
    steps_per_epoch = math.ceil(len(samples) / settings.batch_size)
    total_steps = settings.max_steps or settings.epochs * steps_per_epoch
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, _warmup_linear(settings.warmup_steps, total_steps))
    start_step = 0
    if checkpoint is not None:
        state = torch.load(checkpoint / STATE_FILE, weights_only=False)
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        start_step = int(state["step"])
        logger.info("resuming from %s at step %d", checkpoint, start_step)

    model.train()
    losses: list[float] = []
    t0 = time.perf_counter()
    bar = progress_bar(total=total_steps, initial=start_step, desc="supervisor", unit="step", disable=not progress)
    pad_id = processor.tokenizer.pad_token_id
    same_task = _by_task(samples)
    for step in range(start_step, total_steps):
        chosen = _batch_samples(samples, step, settings.batch_size, settings.seed)
        shown = image_sources(chosen, same_task, step, settings.seed, settings.image_mismatch_fraction)
        batch = collate([encode_example(processor, seen.image, s.prompt, s.target, config.system_prompt,
                                        seen.previous_image, supervisor.image_input)
                         for s, seen in zip(chosen, shown)], pad_id)
        loss = model(**batch).loss
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, settings.grad_clip)
        optimizer.step()
        scheduler.step()
        losses.append(float(loss.detach()))
        bar.update(1)
        bar.set_postfix(loss=f"{losses[-1]:.3f}", refresh=False)
        done = step + 1
        if done % settings.checkpoint_every == 0 and done < total_steps:
            _save_checkpoint(out_dir, done, supervisor, optimizer, scheduler, settings.keep_checkpoints)
            if not progress:  # runs in the background: say where it is, as the bar would
                recent = losses[-settings.checkpoint_every:]
                logger.info("supervisor step %d of %d: loss %.3f, %.2f s per step", done, total_steps,
                            sum(recent) / len(recent), (time.perf_counter() - t0) / (done - start_step))
    bar.close()
    _save_checkpoint(out_dir, total_steps, supervisor, optimizer, scheduler, settings.keep_checkpoints)
    _save_final(out_dir, config, supervisor)
    trainable = sum(p.numel() for p in params)
    return TrainResult(out_dir=out_dir, steps=total_steps, resumed_from_step=start_step, losses=tuple(losses),
                       seconds=time.perf_counter() - t0, trainable_parameters=trainable, vision_pretrain=vision)


def _model_for(config: SupervisorConfig, samples: list[SupervisorSample], checkpoint: Path | None) -> SupervisorModel:
    """A fresh model, or the one in `checkpoint` (a full model, or a LoRA adapter on the base)."""
    if checkpoint is None:
        tokenizer = None
        if not config.pretrained_dir:
            tokenizer = train_tokenizer(corpus(samples), vocab_size=config.tiny.vocab_size)
            logger.info("trained a %d-token byte-level BPE on %d samples", len(tokenizer), len(samples))
        return build_model(config, tokenizer)
    if config.lora.enabled:
        from peft import PeftModel

        base = load_pretrained(config.pretrained_dir, config.architecture, config.torch_dtype)
        return dataclasses.replace(base, model=PeftModel.from_pretrained(base.model, checkpoint, is_trainable=True))
    return load_pretrained(checkpoint, config.architecture, config.torch_dtype)


def _vision_stage(config: SupervisorConfig, samples: list[SupervisorSample], supervisor: SupervisorModel,
                  out_dir: Path, *, fresh: bool, progress: bool) -> dict:
    """Pretrain a fresh model's vision tower when asked (a resumed one has it in its checkpoint), and
    freeze the tower when asked, in every run: a fine-tune of a frozen-tower model keeps it fixed too."""
    settings = config.vision_pretrain
    summary = {}
    summary_path = out_dir / VISION_FILE
    if settings.epochs and fresh:
        result = pretrain_vision_tower(supervisor, samples, settings, progress=progress)
        summary = {**result.summary(), "history": list(result.history)}
        atomic_write_text(summary_path, json.dumps(summary, indent=1))
    elif settings.epochs and summary_path.is_file():
        summary = json.loads(summary_path.read_text())
    if settings.freeze and not config.lora.enabled:  # LoRA trains the language model's adapters only
        freeze_vision_tower(supervisor.model)
    return {k: v for k, v in summary.items() if k != "history"}


def _batch_samples(samples: list[SupervisorSample], step: int, batch_size: int, seed: int) -> list[SupervisorSample]:
    """The batch of optimiser step `step`: a fixed function of (seed, step), so resuming replays the order."""
    per_epoch = math.ceil(len(samples) / batch_size)
    epoch, index = divmod(step, per_epoch)
    order = np.random.default_rng([seed, epoch]).permutation(len(samples))
    return [samples[i] for i in order[index * batch_size:(index + 1) * batch_size]]


def _by_task(samples: list[SupervisorSample]) -> dict[str, list[SupervisorSample]]:
    """The distinct samples of each task: repeated help samples are the same object, and counting them
    would make wrecked scenes the donors several times their share (and a swap find its own image)."""
    grouped: dict[str, dict[int, SupervisorSample]] = {}
    for s in samples:
        grouped.setdefault(s.task, {})[id(s)] = s
    return {task: list(found.values()) for task, found in grouped.items()}


def image_sources(batch: list[SupervisorSample], same_task: dict[str, list[SupervisorSample]], step: int,
                  seed: int, mismatch_fraction: float) -> list[SupervisorSample]:
    """The sample whose image(s) each sample of a batch is trained on: itself, or (modality dropout) with
    probability `mismatch_fraction` another sample of the same task, so the swap cannot be told by the
    scene's kind. A fixed function of (seed, step), so a resumed run sees the same images."""
    if not mismatch_fraction:
        return list(batch)
    rng = np.random.default_rng([seed, step, 1])
    sources = []
    for s in batch:
        donors = same_task[s.task]
        swap, pick = rng.random() < mismatch_fraction, int(rng.integers(len(donors)))
        if swap and len(donors) > 1:
            sources.append(donors[pick] if donors[pick] is not s else donors[(pick + 1) % len(donors)])
        else:
            sources.append(s)
    return sources


def _warmup_linear(warmup: int, total: int):
    """Linear warm-up, then linear decay to 10% of the peak rate."""
    def factor(step: int) -> float:
        if step < warmup:
            return (step + 1) / warmup
        return max(0.1, 1.0 - 0.9 * (step - warmup) / max(1, total - warmup))
    return factor


def latest_checkpoint(out_dir: Path) -> Path | None:
    found = sorted(p for p in Path(out_dir).glob(_CHECKPOINT_PREFIX + "*")
                   if p.is_dir() and (p / STATE_FILE).is_file() and p.name[len(_CHECKPOINT_PREFIX):].isdigit())
    return found[-1] if found else None


def _save_checkpoint(out_dir: Path, step: int, supervisor: SupervisorModel, optimizer, scheduler, keep: int) -> None:
    final = out_dir / f"{_CHECKPOINT_PREFIX}{step:06d}"
    tmp = out_dir / f".tmp-{final.name}-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    supervisor.model.save_pretrained(tmp)
    supervisor.processor.save_pretrained(tmp)
    torch.save({"optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(), "step": step},
               tmp / STATE_FILE)
    shutil.rmtree(final, ignore_errors=True)
    os.replace(tmp, final)
    old = sorted(p for p in out_dir.glob(_CHECKPOINT_PREFIX + "*") if p.is_dir())
    for p in old[:-keep]:
        shutil.rmtree(p, ignore_errors=True)


def _save_final(out_dir: Path, config: SupervisorConfig, supervisor: SupervisorModel) -> None:
    """The plain model (LoRA merged unless asked not to) + processor + the config that made it."""
    model = supervisor.model
    saved_config = config
    if config.lora.enabled:
        if config.lora.merge_on_save:
            model = model.merge_and_unload()
            # Keep pretrained_dir as a record of the base; the merged weights load from out_dir.
            saved_config = dataclasses.replace(config, lora=dataclasses.replace(config.lora, enabled=False))
        else:
            # An unmerged adapter is read back on top of pretrained_dir.
            model.save_pretrained(out_dir / "adapter")
            model = None
    if model is not None:
        model.save_pretrained(out_dir)
    supervisor.processor.save_pretrained(out_dir)
    atomic_write_text(out_dir / CONFIG_FILE, yaml.safe_dump(to_plain(saved_config), sort_keys=False))

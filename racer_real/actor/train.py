"""`train_actor(config, samples, out_dir)`: the actor's training loop, one plain function.

Runs as is on one CPU or GPU, and under `torchrun --nproc-per-node N` as DDP with no code change
(the process group is taken from torchrun's environment). Deterministic for a seed: the batch
order and each step's augmentation are derived from (seed, step, rank), and the torch RNG state is
checkpointed, so a resumed run takes the same steps as an uninterrupted one.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import time
from pathlib import Path

import torch

from racer_real.actor.augment import jitter_colours, se3_augment
from racer_real.actor.checkpoint import load_checkpoint, load_train_state, save_checkpoint
from racer_real.actor.config import ActorConfig
from racer_real.actor.data import ActorBatch, ActorDataset, ActorSample, collate
from racer_real.actor.inputs import ActorInputs
from racer_real.actor.language import LanguageEncoder, build_language_encoder
from racer_real.actor.losses import actor_loss
from racer_real.actor.model import MultiViewTransformer
from racer_real.actor.optim import build_optimizer, warmup_cosine
from racer_real.cli import progress_bar
from racer_real.errors import ConfigError

logger = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True, kw_only=True)
class TrainResult:
    start_step: int  # 0, or the step a resumed run continued from
    step: int  # the step the checkpoint in `checkpoint_dir` holds
    losses: tuple[float, ...]  # per step of this call (rank 0's batch)
    wall_s: float
    samples_per_s: float  # all ranks together
    checkpoint_dir: str
    model: MultiViewTransformer = dataclasses.field(repr=False, compare=False)  # the trained weights, in memory


@dataclasses.dataclass(frozen=True)
class _Dist:
    rank: int = 0
    world: int = 1
    local_rank: int = 0

    @classmethod
    def from_env(cls) -> "_Dist":
        world = int(os.environ.get("WORLD_SIZE", "1"))
        if world == 1:
            return cls()
        return cls(int(os.environ["RANK"]), world, int(os.environ.get("LOCAL_RANK", "0")))


def _batch_indices(step: int, n: int, batch: int, dist: _Dist, seed: int) -> list[int]:
    """Step `step`'s slice of an endless stream of seeded epoch permutations (no sample repeats
    inside an epoch; every rank takes its own part of the global batch)."""
    start = (step * dist.world + dist.rank) * batch
    out, perms = [], {}
    for pos in range(start, start + batch):
        epoch = pos // n
        if epoch not in perms:
            perms[epoch] = torch.randperm(n, generator=torch.Generator().manual_seed(seed * 100_003 + epoch))
        out.append(int(perms[epoch][pos % n]))
    return out


def augment_batch(batch: ActorBatch, inputs: ActorInputs, config: ActorConfig, gen: torch.Generator) -> ActorBatch:
    """The batch's clouds, gripper poses and targets moved by one random SE(3) transform each (RVT),
    then its colours jittered when the recipe asks (drawn after, so recipes without it are unchanged)."""
    t = config.train
    pts, X, pos, quat = se3_augment(batch.points, batch.X_BaseEE, batch.target_position, batch.target_quat,
                                    inputs.cube, t.augment_xyz_fraction, t.augment_yaw_deg, gen,
                                    canonical_half_turn=t.canonical_half_turn)
    colors = jitter_colours(batch.colors, t.colour_brightness, t.colour_saturation, t.colour_hue_deg,
                            t.colour_channel_gain, gen)
    return dataclasses.replace(batch, points=pts, colors=colors, X_BaseEE=X, target_position=pos, target_quat=quat)


def train_actor(config: ActorConfig, samples: list[ActorSample], out_dir: str | Path, *,
                language_encoder: LanguageEncoder | None = None, resume: bool = True,
                stop_after: int | None = None, device: str | None = None, progress: bool = True,
                language_cache_dir: str | Path | None = None) -> TrainResult:
    """Train (or resume training) the actor on `samples`; checkpoints go to `out_dir`.

    `stop_after` ends this call at that absolute step (the schedule still spans `config.train.steps`),
    which is how a long run is split into resumable pieces.
    """
    t = config.train
    dist = _Dist.from_env()
    if dist.world > 1 and not torch.distributed.is_initialized():
        torch.distributed.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    if device is None:
        device = f"cuda:{dist.local_rank}" if torch.cuda.is_available() else "cpu"
    dataset = ActorDataset(samples)
    out_dir = Path(out_dir)
    end = t.steps if stop_after is None else min(stop_after, t.steps)

    torch.manual_seed(t.seed)
    encoder = language_encoder or build_language_encoder(
        config.language_encoder, config.language_model_path, config.max_language_tokens, language_cache_dir)
    inputs = ActorInputs(config, encoder)
    model = MultiViewTransformer(config, encoder.dim).to(device)
    optimizer = build_optimizer(t.optimizer, model.parameters(), t.lr, t.weight_decay)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, warmup_cosine(t.warmup_steps, t.steps, t.min_lr_ratio))
    start = 0
    state = load_train_state(out_dir) if resume else None
    if state is not None:
        saved_config, saved_model, weights_step = load_checkpoint(out_dir)
        if saved_config != config:
            raise ConfigError(f"{out_dir} holds a run with another config; pick a new out_dir or pass resume=False")
        if weights_step != state["step"]:
            raise ConfigError(f"{out_dir}: weights are at step {weights_step} but the train state at step "
                              f"{state['step']}; delete {out_dir / 'train_state.pt'} to restart from the weights")
        model.load_state_dict(saved_model.state_dict())
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        torch.set_rng_state(state["rng"])
        start = state["step"]
        logger.info("resuming %s from step %d", out_dir, start)
    net = model
    if dist.world > 1:
        net = torch.nn.parallel.DistributedDataParallel(model, device_ids=[dist.local_rank] if device != "cpu" else None)

    def checkpoint(step: int) -> None:
        if dist.rank == 0:
            save_checkpoint(out_dir, model, config, step, {"optimizer": optimizer.state_dict(),
                                                            "scheduler": scheduler.state_dict(),
                                                            "rng": torch.get_rng_state()})

    losses: list[float] = []
    bar = progress_bar(total=end, initial=start, desc=f"actor[{config.name}]", unit="step",
               disable=not progress or dist.rank != 0, dynamic_ncols=True)
    net.train()
    t0 = time.perf_counter()
    for step in range(start, end):
        idx = _batch_indices(step, len(dataset), t.batch_size, dist, t.seed)
        gen = torch.Generator().manual_seed((t.seed * 1_000_003 + step) * 64 + dist.rank)
        batch = collate([dataset[i] for i in idx], config.max_points, gen)
        if t.augment:
            batch = augment_batch(batch, inputs, config, gen)
        targets = inputs.targets(batch, device)
        outputs = net(**inputs.model_inputs(batch, device), focus=targets["heatmap"])
        loss, parts = actor_loss(outputs, targets)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if t.grad_clip_norm > 0:
            torch.nn.utils.clip_grad_norm_(model.parameters(), t.grad_clip_norm)
        optimizer.step()
        scheduler.step()
        losses.append(float(loss.detach()))
        done = step + 1 - start
        rate = done * t.batch_size * dist.world / (time.perf_counter() - t0)
        bar.set_postfix(loss=f"{losses[-1]:.3f}", trans=f"{parts['translation']:.2f}", rot=f"{parts['rotation']:.2f}",
                        lr=f"{scheduler.get_last_lr()[0]:.2e}", samples_s=f"{rate:.1f}", refresh=False)
        bar.update(1)
        if (step + 1) % t.checkpoint_every == 0 and step + 1 < end:
            checkpoint(step + 1)
    bar.close()
    wall = time.perf_counter() - t0
    checkpoint(end)
    if dist.world > 1:
        torch.distributed.barrier()
    n_done = end - start
    return TrainResult(start_step=start, step=end, losses=tuple(losses), wall_s=wall,
                       samples_per_s=n_done * t.batch_size * dist.world / wall if n_done else 0.0,
                       checkpoint_dir=str(out_dir), model=model)

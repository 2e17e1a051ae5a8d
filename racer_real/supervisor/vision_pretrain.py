"""A first training stage for the supervisor's vision tower: name the next step from the image alone.

Trained jointly from random weights, the tiny supervisor learned to answer from the text and ignore
its image (shuffled images changed none of its replies, docs/training.md). Here the tower learns
first, with a linear head on the mean of the patch features the language model will read, to
predict the next instruction's directions (multi-label) and gripper action (open / close / none),
and, as asked (`targets`), whether the scene is beyond recovery, the one thing the text cannot tell;
the directions can instead have one head per training goal (`goal_directions`: which way to go
depends on what the goal names), or those heads on first steps alone (`first_directions`: where the goal's
object lies, read before anything has happened). The epoch kept is the one that reads held-out episode families best
(`keep_by`): on the training families alone the tower memorises scenes, which the validation families
expose.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Iterator, Sequence

import numpy as np
import torch

from racer_real.cli import progress_bar
from racer_real.errors import ConfigError
from racer_real.language.heuristic import DIRECTION_NAMES
from racer_real.language.semantics import read_instruction
from racer_real.supervisor.config import VisionPretrainSettings
from racer_real.supervisor.data import SupervisorSample
from racer_real.supervisor.model import SupervisorModel

logger = logging.getLogger(__name__)

GRIPPER_CLASSES = ("open", "close", None)


@dataclasses.dataclass(frozen=True, kw_only=True)
class VisionPretrainResult:
    best_epoch: int  # 1-based; the last epoch when there were no validation families
    history: tuple[dict, ...]  # per epoch: train_loss and, with validation, val_loss, val_directions, val_gripper
    train_images: int
    validation_images: int
    validation_families: int

    def summary(self) -> dict:
        best = self.history[self.best_epoch - 1]
        return {"vision_best_epoch": self.best_epoch, "vision_train_images": self.train_images,
                "vision_validation_images": self.validation_images,
                "vision_validation_families": self.validation_families,
                **{f"vision_{k}": v for k, v in best.items() if k.startswith("val_")}}


def vision_tower(model: torch.nn.Module) -> torch.nn.Module:
    """The CLIP tower inside a LlavaForConditionalGeneration."""
    inner = getattr(model, "model", None)
    tower = getattr(inner, "vision_tower", None)
    if tower is None:
        raise ConfigError(f"{type(model).__name__} has no model.vision_tower to pretrain")
    return tower


def freeze_vision_tower(model: torch.nn.Module) -> None:
    for p in vision_tower(model).parameters():
        p.requires_grad_(False)


def pretrain_vision_tower(supervisor: SupervisorModel, samples: Sequence[SupervisorSample],
                          settings: VisionPretrainSettings, progress: bool = True) -> VisionPretrainResult:
    """Train `supervisor`'s tower in place; it ends holding the weights of the best epoch."""
    if settings.epochs <= 0:
        raise ConfigError("vision_pretrain.epochs is 0: nothing to pretrain")
    images = _images(samples, settings.targets)
    train, val = _split_families(images, settings.validation_fraction, settings.seed)
    config = supervisor.model.config
    layer = config.vision_feature_layer
    if not isinstance(layer, int):
        raise ConfigError(f"vision pre-training reads one feature layer; the model selects {layer!r}")
    drop_cls = config.vision_feature_select_strategy == "default"
    tower = vision_tower(supervisor.model)
    goals = sorted({s.goal for s in train}) if _goal_head(settings.targets) else []
    parts = _head_parts(settings.targets, len(goals))
    head = torch.nn.Linear(config.vision_config.hidden_size, max(part.stop for part in parts.values()))
    generator = torch.Generator().manual_seed(settings.seed)
    torch.nn.init.normal_(head.weight, std=0.02, generator=generator)
    torch.nn.init.zeros_(head.bias)
    optimizer = torch.optim.AdamW([*tower.parameters(), *head.parameters()], lr=settings.lr,
                                  weight_decay=settings.weight_decay)

    def logits(batch: Sequence[SupervisorSample]) -> torch.Tensor:
        # The processor's own resize and normalisation: the tower learns on what it will be shown.
        values = supervisor.tower_pixels([s.image for s in batch], [s.previous_image for s in batch])
        hidden = tower(values, output_hidden_states=True).hidden_states[layer]
        return head((hidden[:, 1:] if drop_cls else hidden).mean(dim=1))

    train_labels = _labels(train, goals)  # read once: the regexes would otherwise run every epoch
    val_labels = _labels(val, goals) if val else None
    if "ruin" in parts and not train_labels.ruin.any():
        raise ConfigError("vision_pretrain.targets has 'ruin' but the training families hold no catastrophic "
                          "step: merge an ask-for-help augmentation into the store (docs/augment_annotate.md)")

    history: list[dict] = []
    best_epoch, best_score, best_state = 0, -1.0, None
    was_training = tower.training
    bar = progress_bar(total=settings.epochs, desc="vision tower", unit="epoch", disable=not progress)
    for epoch in range(1, settings.epochs + 1):
        tower.train()
        total, seen = 0.0, 0
        for picked in _batches(train_labels, settings.batch_size, "ruin" in parts, settings.seed, epoch):
            loss = _loss(logits([train[i] for i in picked]), train_labels.pick(picked), parts)
            if loss.requires_grad:  # else nothing to learn here (first_directions, and no first step in it)
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()
            total += float(loss.detach()) * len(picked)
            seen += len(picked)
        record = {"epoch": epoch, "train_loss": total / seen}
        if val:
            tower.eval()
            with torch.no_grad():
                record.update(_evaluate(logits, val, val_labels, parts, settings.batch_size))
        history.append(record)
        score = _score(record, epoch, settings.keep_by)
        if score > best_score:
            best_epoch, best_score = epoch, score
            best_state = {k: v.detach().clone() for k, v in tower.state_dict().items()}
        logger.info("vision tower epoch %d: %s", epoch,
                    ", ".join(f"{k} {v:.4f}" for k, v in record.items() if k != "epoch"))
        bar.update(1)
    bar.close()
    tower.load_state_dict(best_state)
    tower.train(was_training)
    return VisionPretrainResult(best_epoch=best_epoch, history=tuple(history), train_images=len(train),
                                validation_images=len(val), validation_families=len({_family(s) for s in val}))


def _images(samples: Sequence[SupervisorSample], targets: Sequence[str]) -> list[SupervisorSample]:
    """The samples the head learns from: catastrophic steps name no instruction, so they come in only to be
    told apart ("ruin"), once each (a recipe repeats them)."""
    named = [s for s in samples if not s.ask_for_help]
    if not named:
        raise ConfigError("no samples with an instruction to pretrain the vision tower on")
    if "ruin" not in targets:
        return named
    ruined = {(s.episode_id, s.step_index): s for s in samples if s.ask_for_help}
    return named + list(ruined.values())


def _head_parts(targets: Sequence[str], n_goals: int = 0) -> dict[str, slice]:
    widths = {"directions": len(DIRECTION_NAMES), "goal_directions": n_goals * len(DIRECTION_NAMES),
              "first_directions": n_goals * len(DIRECTION_NAMES), "gripper": len(GRIPPER_CLASSES), "ruin": 1}
    parts, start = {}, 0
    for name in targets:
        parts[name] = slice(start, start + widths[name])
        start += widths[name]
    return parts


@dataclasses.dataclass(frozen=True)
class _Labels:
    directions: torch.Tensor  # (N, directions) multi-hot; zeros on a ruined step
    gripper: torch.Tensor  # (N,) class index into GRIPPER_CLASSES
    ruin: torch.Tensor  # (N,) 1.0 on a catastrophic step
    goal: torch.Tensor  # (N,) index of the goal's direction head; -1 for a goal no training sample has
    first: torch.Tensor  # (N,) True on an episode's first step

    def pick(self, index) -> _Labels:
        return _Labels(self.directions[index], self.gripper[index], self.ruin[index], self.goal[index],
                       self.first[index])


def _labels(samples: Sequence[SupervisorSample], goals: Sequence[str] = ()) -> _Labels:
    """Directions (multi-hot) and gripper class, read from the next instruction as the agreement score reads
    them, whether the step is catastrophic, and which of `goals` it pursues."""
    read = [read_instruction(s.next_instruction) for s in samples]
    directions = torch.tensor([[d in r.directions for d in DIRECTION_NAMES] for r in read], dtype=torch.float32)
    index = {goal: i for i, goal in enumerate(goals)}
    return _Labels(directions, torch.tensor([GRIPPER_CLASSES.index(r.gripper) for r in read]),
                   torch.tensor([float(s.ask_for_help) for s in samples]),
                   torch.tensor([index.get(s.goal, -1) for s in samples]),
                   torch.tensor([s.step_index == 0 for s in samples]))


def _goal_head(targets) -> str | None:
    """The direction target with one head per goal, if any."""
    return next((t for t in ("goal_directions", "first_directions") if t in targets), None)


def _batches(labels: _Labels, batch_size: int, balanced: bool, seed: int, epoch: int) -> Iterator[np.ndarray]:
    """One epoch's batches of sample indices. Balanced (for "ruin"): every named step once, each batch
    filled half with ruined scenes drawn again and again; they are a few in a hundred, and a loss weighted
    up by that much kept the tower at chance (docs/training.md)."""
    rng = np.random.default_rng([seed, epoch])
    if not balanced:
        order = rng.permutation(len(labels.ruin))
        for start in range(0, len(order), batch_size):
            yield order[start:start + batch_size]
        return
    ruined, named = np.flatnonzero(labels.ruin.numpy() > 0), rng.permutation(np.flatnonzero(labels.ruin.numpy() == 0))
    half = max(batch_size // 2, 1)
    for start in range(0, len(named), half):
        part = named[start:start + half]
        yield np.concatenate([part, rng.choice(ruined, size=len(part))])


def _direction_logits(logits: torch.Tensor, labels: _Labels,
                      parts: dict[str, slice]) -> tuple[torch.Tensor, torch.Tensor] | None:
    """The direction logits and labels of the named steps that have a head: the shared one, or their goal's
    (on first steps alone for "first_directions")."""
    keep = labels.ruin == 0
    if "directions" in parts:
        return logits[keep][:, parts["directions"]], labels.directions[keep]
    target = _goal_head(parts)
    if target is None:
        return None
    keep = keep & (labels.goal >= 0) & (labels.first if target == "first_directions" else True)
    part = parts[target]
    blocks = logits[keep][:, part].reshape(-1, (part.stop - part.start) // len(DIRECTION_NAMES), len(DIRECTION_NAMES))
    return blocks[torch.arange(len(blocks)), labels.goal[keep]], labels.directions[keep]


def _loss(logits: torch.Tensor, labels: _Labels, parts: dict[str, slice]) -> torch.Tensor:
    named = labels.ruin == 0
    loss = logits.new_zeros(())
    directions = _direction_logits(logits, labels, parts)
    if directions is not None and len(directions[1]):
        loss = loss + torch.nn.functional.binary_cross_entropy_with_logits(*directions)
    if "gripper" in parts and named.any():
        loss = loss + torch.nn.functional.cross_entropy(logits[named][:, parts["gripper"]], labels.gripper[named])
    if "ruin" in parts:
        loss = loss + torch.nn.functional.binary_cross_entropy_with_logits(
            logits[:, parts["ruin"]].squeeze(1), labels.ruin)
    return loss


def _evaluate(logits, val: list[SupervisorSample], labels: _Labels, parts: dict[str, slice],
              batch_size: int) -> dict:
    """Held-out loss, exact direction-set and gripper accuracy on the named steps, ruin recall, false alarms
    and ranking (AUC)."""
    loss, directions_right, directions_seen, gripper_right, ruin_caught, ruin_false = 0.0, 0, 0, 0, 0, 0
    ruin_scores = []
    for start in range(0, len(val), batch_size):
        out = logits(val[start:start + batch_size])
        want = labels.pick(slice(start, start + batch_size))
        loss += float(_loss(out, want, parts)) * len(out)
        named = want.ruin == 0
        directions = _direction_logits(out, want, parts)
        if directions is not None:
            directions_right += int(((directions[0] > 0).float() == directions[1]).all(dim=1).sum())
            directions_seen += len(directions[1])
        if "gripper" in parts:
            gripper_right += int((out[named][:, parts["gripper"]].argmax(dim=1) == want.gripper[named]).sum())
        if "ruin" in parts:
            ruin_scores.append(out[:, parts["ruin"]].squeeze(1))
            called = ruin_scores[-1] > 0
            ruin_caught += int((called & ~named).sum())
            ruin_false += int((called & named).sum())
    n_named, n_ruined = int((labels.ruin == 0).sum()), int(labels.ruin.sum())
    record = {"val_loss": loss / len(val)}
    if "directions" in parts or _goal_head(parts):
        record["val_directions"] = directions_right / max(directions_seen, 1)
    if "gripper" in parts:
        record["val_gripper"] = gripper_right / max(n_named, 1)
    if "ruin" in parts:
        record["val_ruin_false"] = ruin_false / max(n_named, 1)
        if n_ruined:
            record["val_ruin_recall"] = ruin_caught / n_ruined
        if n_ruined and n_named:
            record["val_ruin_auc"] = _auc(torch.cat(ruin_scores).numpy(), labels.ruin.numpy() > 0)
    return record


def _auc(scores: np.ndarray, positive: np.ndarray) -> float:
    """The chance that a positive scores above a negative (ties count half)."""
    above = scores[positive][:, None] - scores[~positive][None, :]
    return float((above > 0).mean() + 0.5 * (above == 0).mean())


def _score(record: dict, epoch: int, keep_by: str = "auto") -> float:
    """How well an epoch reads held-out families: as `keep_by` "ruin_ranking" how well it ranks their wrecks
    (when they hold one); else directions when it reads them, else ruined scenes told apart (balanced
    accuracy), or as "ruin_ranking_and_directions" the mean of that ranking and the directions; without
    validation the last epoch wins."""
    if keep_by == "ruin_ranking_and_directions" and "val_ruin_auc" in record and "val_directions" in record:
        return (record["val_ruin_auc"] + record["val_directions"]) / 2
    if keep_by.startswith("ruin_ranking") and "val_ruin_auc" in record:
        return record["val_ruin_auc"]
    if "val_directions" in record:
        return record["val_directions"]
    if "val_ruin_false" in record:
        return (record.get("val_ruin_recall", 0.0) + 1.0 - record["val_ruin_false"]) / 2
    return float(epoch)


def _split_families(samples: list[SupervisorSample], fraction: float,
                    seed: int) -> tuple[list[SupervisorSample], list[SupervisorSample]]:
    """Whole episode families out for validation: siblings share a scene, so one in each half would leak."""
    families = sorted({_family(s) for s in samples})
    if fraction == 0 or len(families) < 2:
        return list(samples), []
    n_val = min(max(1, round(fraction * len(families))), len(families) - 1)
    held = {families[i] for i in np.random.default_rng(seed).permutation(len(families))[:n_val]}
    return [s for s in samples if _family(s) not in held], [s for s in samples if _family(s) in held]


def _family(sample: SupervisorSample) -> str:
    return sample.family or sample.episode_id

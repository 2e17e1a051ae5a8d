"""From an episode store to the actor's and the supervisor's training and validation samples.

The split is by episode (an augmented episode and its parent share a scene, so they go to the
same side) and deterministic for the recipe's seed.
"""

from __future__ import annotations

import collections
import dataclasses
import logging
from pathlib import Path

import numpy as np

from racer_real.actor.config import ActorConfig
from racer_real.actor.data import (ActorSample, is_approach, refined_by_stage_two, sample_from_observation,
                                   stage_two_sample)
from racer_real.actor.language import format_language
from racer_real.annotation.context import step_contexts
from racer_real.annotation.scene_file import scene_objects_of
from racer_real.annotation.template import rewordings
from racer_real.contracts import Observation, Waypoint
from racer_real.dataset.schema import Episode, Step, TransitionType
from racer_real.dataset.store import EpisodeStore
from racer_real.errors import DatasetError
from racer_real.training.recipe import Recipe

logger = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Split:
    train: tuple[Episode, ...]
    validation: tuple[Episode, ...]
    replay: tuple[Episode, ...] = ()  # another store's episodes, trained on beside `train` (--replay)

    def summary(self) -> dict:
        def count(episodes):
            return dict(collections.Counter(e.task for e in episodes))

        transitions = collections.Counter(s.transition_type.value for e in self.train for s in e.steps)
        summary = {"train_episodes": len(self.train), "validation_episodes": len(self.validation),
                   "train_by_task": count(self.train), "validation_by_task": count(self.validation),
                   "train_steps_by_transition": dict(transitions)}
        if self.replay:
            summary["replay_by_task"] = count(self.replay)
        return summary


def _recipe_episodes(store_path: str | Path, recipe: Recipe) -> list[Episode]:
    store = EpisodeStore(store_path)
    episodes = [e for e in store if not recipe.tasks or e.task in recipe.tasks]
    if not episodes:
        raise DatasetError(f"{store_path} holds no episodes of tasks {list(recipe.tasks) or 'any'}: record some with "
                           "`python -m racer_real.record_demo` or change the recipe's tasks")
    if recipe.rewordings:  # reworded with the objects annotate labelled with (a scene file wins)
        episodes = [dataclasses.replace(e, info=dataclasses.replace(e.info, scene_objects=scene_objects_of(store, e)))
                    for e in episodes]
    return episodes


def load_split(store_path: str | Path, recipe: Recipe, replay_path: str | Path | None = None) -> Split:
    """The store's episodes of the recipe's tasks, split into train and validation by episode
    family; with `replay_path`, that store's episodes of the recipe's tasks as the replay."""
    episodes = _recipe_episodes(store_path, recipe)
    replay = tuple(_recipe_episodes(replay_path, recipe)) if replay_path is not None else ()
    families = sorted({e.info.parent_id or e.episode_id for e in episodes})
    n_val = 0
    if recipe.validation_fraction > 0 and len(families) > 1:
        n_val = max(1, round(recipe.validation_fraction * len(families)))
    order = np.random.default_rng(recipe.seed).permutation(len(families))
    held_out = {families[i] for i in order[:n_val]}
    train = tuple(e for e in episodes if (e.info.parent_id or e.episode_id) not in held_out)
    validation = tuple(e for e in episodes if (e.info.parent_id or e.episode_id) in held_out)
    return Split(train=train, validation=validation, replay=replay)


def instruction_for(step, goal: str, field: str) -> str:
    """The actor's instruction for a step: the recipe's field, the heuristic when it is unannotated,
    or the goal itself for `none`."""
    if field == "none":
        return goal
    text = getattr(step.instructions, field) or step.instructions.heuristic
    if not text:
        raise DatasetError(f"a step has no {field!r} nor heuristic instruction: run `python -m racer_real.annotate` "
                           "on the store first")
    return text


@dataclasses.dataclass(frozen=True)
class ImitatedStep:
    """One step the actor learns from: what it saw (decoded on use), its language, and the waypoint taken."""

    step: Step
    goal: str
    instruction: str
    task: str
    replayed: bool = False  # from the --replay store, not the store trained on
    wordings: tuple[str, ...] = ()  # the recipe's `rewordings` of `instruction`

    @property
    def observation(self) -> Observation:
        return self.step.observation

    @property
    def action(self) -> Waypoint:
        return self.step.action


def imitated_steps(episodes, recipe: Recipe, replayed: bool = False) -> list[ImitatedStep]:
    """Every step of `episodes` whose transition the recipe imitates, with the recipe's instruction
    (with `expert_steps_once`, not the expert steps of an episode whose demo is among `episodes`)."""
    present = {e.episode_id for e in episodes if e.episode_id} if recipe.expert_steps_once else set()

    def imitated(episode, step) -> bool:
        if step.action is None or step.transition_type.value not in recipe.transitions:
            return False
        return not (step.transition_type is TransitionType.EXPERT and episode.info.parent_id in present)

    def wordings(episode) -> list[tuple[str, ...]]:
        if not recipe.rewordings:
            return [()] * len(episode.steps)
        contexts = step_contexts(episode, episode.info.scene_objects)
        return rewordings(contexts, episode.info.scene_objects, episode_key=episode.episode_id or "",
                          count=recipe.rewordings, field=recipe.instruction_field)

    return [ImitatedStep(step, episode.goal, instruction_for(step, episode.goal, recipe.instruction_field),
                         episode.task, replayed, others)
            for episode in episodes for step, others in zip(episode.steps, wordings(episode))
            if imitated(episode, step)]


def training_steps(split: Split, recipe: Recipe) -> list[ImitatedStep]:
    """The actor's training steps: the split's, then its replay's steps of `recipe.replay_transitions`."""
    replayed = dataclasses.replace(recipe, transitions=recipe.replay_transitions, expert_steps_once=False)
    return imitated_steps(split.train, recipe) + imitated_steps(split.replay, replayed, replayed=True)


def balance_tasks(items: list, tasks: list[str]) -> list:
    """`items` (one per entry of `tasks`) with each task's items repeated round(largest task's
    count / its own) times, as references: the rarer tasks' samples come up as often per epoch."""
    if len(items) != len(tasks):
        raise ValueError(f"{len(items)} items but {len(tasks)} task names")
    by_task: dict[str, list] = {}
    for item, task in zip(items, tasks):
        by_task.setdefault(task, []).append(item)
    largest = max((len(v) for v in by_task.values()), default=0)
    return [item for group in by_task.values() for item in group * max(1, round(largest / len(group)))]


def _repeat_where(items: list, steps: list[ImitatedStep], times: int, chosen) -> list:
    """`items` (one per entry of `steps`) with each whose step `chosen` picks `times` times in all."""
    if len(items) != len(steps):
        raise ValueError(f"{len(items)} items but {len(steps)} steps")
    return [item for item, s in zip(items, steps) for _ in range(times if chosen(s) else 1)]


def repeat_far_targets(items: list, steps: list[ImitatedStep], times: int, far_m: float) -> list:
    """`items` (one per entry of `steps`) with each whose step's target lies more than `far_m` from
    the gripper across the table (in x and y) `times` times in all (as references). Those are the
    approaches to the next object; lifts, descents and grasps start above or at their target."""
    return _repeat_where(items, steps, times, lambda s: is_approach(s.action.position, s.step.X_BaseEE, far_m))


CORRECTIONS = (TransitionType.RECOVERY, TransitionType.INTERMEDIATE)


def repeat_corrections(items: list, steps: list[ImitatedStep], times: int) -> list:
    """`items` (one per entry of `steps`) with each whose step is a correction after a mistake (a
    recovery or intermediate step) `times` times in all (as references)."""
    return _repeat_where(items, steps, times, lambda s: s.step.transition_type in CORRECTIONS)


def repeat_store_steps(items: list, steps: list[ImitatedStep], times: int) -> list:
    """`items` (one per entry of `steps`) with each of the store's own steps (not the replay's)
    `times` times in all (as references): a few real demos beside a large replayed sim store."""
    return _repeat_where(items, steps, times, lambda s: not s.replayed)


def _released(step: ImitatedStep, sample):
    step.step.images.release()  # the sample keeps what it needs of the images
    return sample


def wreck_samples(store_path: str | Path, split: Split, recipe: Recipe) -> list:
    """The catastrophic steps of another store (`train --wrecks`): for the vision tower's ruin stage, and the
    language model's samples where the recipe's supervisor_wreck_repeats asks."""
    samples = _other_store_samples(store_path, split, recipe, "--wrecks", catastrophic_only=True)
    if not samples:
        raise DatasetError(f"{store_path} holds no catastrophic step of tasks {list(recipe.tasks) or 'any'}: augment "
                           "demos with --config augmentation/ask_for_help.yaml (docs/augment_annotate.md)")
    return samples


def first_step_samples(store_path: str | Path, split: Split, recipe: Recipe) -> list:
    """The first steps of another store's episodes (`train --first-steps`): more scenes per goal for the
    supervisor (its language model and a vision stage on first_directions) to learn where the goal's object
    lies; an augmented store's families all start from their demo's one scene."""
    samples = [s for s in _other_store_samples(store_path, split, recipe, "--first-steps")
               if s.step_index == 0 and not s.ask_for_help]
    if not samples:
        raise DatasetError(f"{store_path} holds no annotated first step of tasks {list(recipe.tasks) or 'any'}: "
                           "run `python -m racer_real.annotate` on it")
    return samples


def _other_store_samples(store_path: str | Path, split: Split, recipe: Recipe, flag: str,
                         catastrophic_only: bool = False) -> list:
    """Supervisor samples of another store. Stores number their episodes alike, so ids and families get the
    store's name in front; a scene of the validation split (same task and seed; recordings without a seed
    cannot be told apart) would leak what is held out and is refused."""
    held = {(e.task, e.info.seed) for e in split.validation if e.info.seed is not None}
    episodes = _recipe_episodes(store_path, recipe)
    leaked = sorted({e.episode_id for e in episodes if (e.task, e.info.seed) in held})
    if leaked:
        raise DatasetError(f"{store_path} ({flag}): {len(leaked)} episodes (e.g. {leaked[0]}) show scenes of the "
                           "held-out split; record its demos with another --seed")
    tag = f"{Path(store_path).name}:"
    return [dataclasses.replace(s, episode_id=tag + s.episode_id, family=tag + s.family)
            for s in supervisor_samples(episodes, recipe, catastrophic_only=catastrophic_only)]


def repeat_help(samples: list, times: int) -> list:
    """`samples` with each ask-for-help one `times` times in all (as references)."""
    return samples + [s for s in samples if s.ask_for_help] * (times - 1)


def _reworded(step: ImitatedStep, sample: ActorSample | None) -> ActorSample | None:
    if sample is None or not step.wordings:
        return sample
    return dataclasses.replace(sample, rewordings=tuple(format_language(step.goal, w) for w in step.wordings))


def vary_wordings(samples: list[ActorSample]) -> list[ActorSample]:
    """`samples` (repeats are references to one sample) with the n-th reference to each told its
    move in wording n of (its language, *its rewordings), round and round; the clouds stay shared."""
    seen: dict[int, int] = {}
    varied = []
    for sample in samples:
        n = seen[id(sample)] = seen.get(id(sample), -1) + 1
        wording = n % (1 + len(sample.rewordings))
        varied.append(sample if wording == 0 else
                      dataclasses.replace(sample, language=sample.rewordings[wording - 1]))
    return varied


def actor_samples(steps: list[ImitatedStep], config: ActorConfig) -> list[ActorSample]:
    return [_released(s, _reworded(s, sample_from_observation(s.observation, s.goal, s.instruction, s.action,
                                                              config.bounds, config.voxel_m)))
            for s in steps]


def stage_two_steps(steps: list[ImitatedStep], refiner: ActorConfig) -> list[ImitatedStep]:
    """The steps a second stage (`refiner`, its own config) trains on."""
    return [s for s in steps
            if refined_by_stage_two(refiner, s.action, s.step.X_BaseEE, s.step.gripper_open, s.step.gripper_width_m)]


def stage_two_samples(steps: list[ImitatedStep], config: ActorConfig, refiner: ActorConfig,
                      store_repeats: int = 1) -> list[ActorSample]:
    """Samples of one second stage (`refiner`, one of `config`'s): crops around the labelled position
    of the steps it trains on, each of the store's own `store_repeats` times (as references)."""
    steps = stage_two_steps(steps, refiner)
    crops = [_released(s, _reworded(s, stage_two_sample(s.observation, s.goal, s.instruction, s.action,
                                                        s.action.position, config.bounds, refiner, training=True)))
             for s in steps]
    kept = [(c, s) for c, s in zip(crops, steps) if c is not None]
    return vary_wordings(repeat_store_steps([c for c, _ in kept], [s for _, s in kept], store_repeats))


def scene_object_names(episodes) -> tuple[str, ...]:
    """Every scene object named in `episodes`: what the agreement parser may read as a target."""
    return tuple(sorted({o.name for e in episodes for o in e.info.scene_objects}))


def supervisor_samples(episodes, recipe: Recipe, catastrophic_only: bool = False):
    from racer_real.supervisor.data import samples_from_episodes

    size = (recipe.supervisor_image_px,) * 2 if recipe.supervisor_image_px else None
    return list(samples_from_episodes(episodes, recipe.instruction_field, size, catastrophic_only))

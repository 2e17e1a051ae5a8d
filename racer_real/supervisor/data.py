"""Supervisor training samples from the episode store: one per step.

Step i of an episode holds the observation at keyframe i and the action taken from it. The
supervisor at step i sees the front image of step i, the task goal, the instruction given for
step i-1's action and the heuristic description of how the robot's state changed from step i-1
to step i (a tower whose `tiny.image_input` is not "current" also reads step i-1's); it must say
how that action went and give step i's instruction:

- a catastrophic step (the scene is beyond recovery) -> failure, ask a human for help;
- after a perturbation, or wherever the step records a failure reason -> failure, with the
  failure reason as the analysis in the `rich` variant;
- otherwise -> success.

The first step uses the prompt's first-step variant. Steps without an instruction in the chosen
variant (e.g. the final keyframe) are skipped unless they are catastrophic.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Iterable, Iterator

import numpy as np
from PIL import Image

from racer_real.contracts import Waypoint
from racer_real.dataset.schema import Episode, Step, TransitionType
from racer_real.errors import ConfigError, closest_names
from racer_real.language.heuristic import robot_state_description
from racer_real.language.prompt import HELP_INSTRUCTION, Assessment, build_prompt, compose_reply
from racer_real.supervisor.config import VARIANTS

logger = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class SupervisorSample:
    """One training or evaluation example."""

    image: np.ndarray  # (H, W, 3) uint8 front RGB, resized when the builder was asked to
    previous_image: np.ndarray | None = None  # the step before's front image, alike (None on the first step)
    goal: str
    prev_instruction: str | None  # None on the first step
    state_description: str  # "" on the first step
    target: str  # the reply the supervisor should write
    next_instruction: str  # the instruction inside `target` (for scoring)
    assessment: Assessment
    ask_for_help: bool
    task: str = ""
    episode_id: str = ""
    family: str = ""  # the demo an augmented episode was made from (its own id for a demo)
    step_index: int = 0

    @property
    def prompt(self) -> str:
        return build_prompt(self.goal, self.prev_instruction, self.state_description)


def instruction_of(step: Step, variant: str) -> str:
    if variant not in VARIANTS:
        raise ConfigError(f"unknown instruction variant {variant!r}; {closest_names(variant, VARIANTS)}")
    return getattr(step.instructions, variant)


def samples_from_episode(episode: Episode, variant: str = "rich", image_size: tuple[int, int] | None = None,
                         catastrophic_only: bool = False) -> list[SupervisorSample]:
    """All samples of one episode (with `catastrophic_only`, the ask-for-help ones: no other image is
    decoded); `image_size` (width, height) shrinks images to bound memory."""
    samples = []
    steps = episode.steps
    small: dict[int, np.ndarray] = {}  # step -> its resized image, shared by its sample and the next one's

    def image_of(j: int) -> np.ndarray:
        if j not in small:
            small[j] = _resize(steps[j].rgb, image_size)
            steps[j].images.release()  # keep the (small) copy only: a store's decoded steps do not fit in memory
        return small[j]

    for i, step in enumerate(steps):
        ask_for_help = step.transition_type is TransitionType.CATASTROPHIC
        next_instruction = instruction_of(step, variant)
        if (not next_instruction and not ask_for_help) or (catastrophic_only and not ask_for_help):
            continue
        if i == 0:
            prev_instruction, description = None, ""
            assessment = Assessment.FAILURE if ask_for_help else Assessment.UNKNOWN
            target = compose_reply(assessment, next_instruction, first_step=not ask_for_help,
                                   ask_for_help=ask_for_help)
        else:
            prev = steps[i - 1]
            prev_instruction = instruction_of(prev, variant) or instruction_of(prev, "simple")
            description = _state_description(steps, i)
            failed = (ask_for_help or prev.transition_type is TransitionType.PERTURBATION
                      or bool(step.failure_reason))
            assessment = Assessment.FAILURE if failed else Assessment.SUCCESS
            # Rich instructions usually open with the failure analysis already; do not say it twice.
            analysis = step.failure_reason if (failed and variant == "rich"
                                               and step.failure_reason not in next_instruction) else ""
            target = compose_reply(assessment, next_instruction, analysis, ask_for_help=ask_for_help)
        if ask_for_help:
            next_instruction = HELP_INSTRUCTION
        samples.append(SupervisorSample(
            image=image_of(i), previous_image=image_of(i - 1) if i else None, goal=episode.goal,
            prev_instruction=prev_instruction, state_description=description, target=target,
            next_instruction=next_instruction, assessment=assessment, ask_for_help=ask_for_help, task=episode.task,
            episode_id=episode.episode_id or "", family=episode.info.parent_id or episode.episode_id or "",
            step_index=i))
    return samples


def samples_from_episodes(episodes: Iterable[Episode], variant: str = "rich", image_size: tuple[int, int] | None = None,
                          catastrophic_only: bool = False) -> Iterator[SupervisorSample]:
    """Samples of many episodes (an `EpisodeStore` iterates its episodes one at a time)."""
    for episode in episodes:
        yield from samples_from_episode(episode, variant, image_size, catastrophic_only)


def corpus(samples: Iterable[SupervisorSample]) -> Iterator[str]:
    """Texts to train the tokenizer on: every prompt and every target."""
    for s in samples:
        yield s.prompt
        yield s.target


def _state_description(steps: tuple[Step, ...], i: int) -> str:
    """How the measured EE state changed from step i-1 to step i (collision flags from the actions)."""
    prev, curr = steps[i - 1], steps[i]
    return robot_state_description(_arm_waypoint(prev, _collision_flag(steps, i - 2)),
                                   _arm_waypoint(curr, _collision_flag(steps, i - 1)))


def _arm_waypoint(step: Step, ignore_collision: bool) -> Waypoint:
    return Waypoint.from_pose(step.X_BaseEE, step.gripper_open, ignore_collision)


def _collision_flag(steps: tuple[Step, ...], i: int) -> bool:
    """The ignore-collision flag of the action that led to step i+1 (False before the first)."""
    if i < 0 or steps[i].action is None:
        return False
    return steps[i].action.ignore_collision


def _resize(rgb: np.ndarray, size: tuple[int, int] | None) -> np.ndarray:
    rgb = np.asarray(rgb, dtype=np.uint8)
    if size is None or (rgb.shape[1], rgb.shape[0]) == tuple(size):
        return rgb.copy()
    return np.asarray(Image.fromarray(rgb).resize(tuple(size), Image.BILINEAR))

"""The policy whose own misses `augment --mistakes-from CKPT` rolls out as mistakes (DAgger-style).

RACER's sampled mistakes teach recoveries from the paper's noise; a trained actor misses in its
own way (a few centimetres off, the same way each time for a scene), and after such a miss it is
asked again from a state those samples rarely show. Here the checkpoint is served exactly as
`serve` would (its backend.yaml: test-time augmentation, least turn) and asked, at every crucial
keyframe of a demo, for that keyframe from the demo's recorded step before it, with that step's
instruction as the operator's (the oracle-instructed setting: the supervisor is not asked). A
wrong answer becomes a candidate mistake (`PerturbationSampler.from_prediction`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Callable

from racer_real.contracts import Waypoint
from racer_real.dataset import Episode
from racer_real.errors import ConfigError


def trained_instruction_field(checkpoint_dir: str | Path) -> str:
    """The instruction field the checkpoint's recipe trained its actor on (rich when its card does not say)."""
    from racer_real.training.checkpoint import RacerCheckpoint

    return RacerCheckpoint(checkpoint_dir).card().get("recipe", {}).get("instruction_field", "rich")


def check_instructions(episode: Episode, checkpoint_dir: str | Path) -> None:
    """Raise ConfigError, before any rollout, when the checkpoint needs instructions `episode` lacks."""
    field = trained_instruction_field(checkpoint_dir)
    step = episode.steps[0]
    if field != "none" and not (getattr(step.instructions, field) or step.instructions.heuristic):
        raise ConfigError(f"{checkpoint_dir} was trained on {field!r} instructions and the demos have none "
                          f"({episode.episode_id}): label them first with `python -m racer_real.annotate STORE`")


def load_predictor(checkpoint_dir: str | Path) -> Callable[[Episode, int], Waypoint]:
    """`predict(episode, i)`: the checkpoint's answer for keyframe i of `episode`, asked with the
    instruction its recipe trained it on (`instruction_field` in its model card; rich when the card
    does not say): the step's own where the demos were annotated, else the heuristic one; the goal
    for `none` (the RVT baseline)."""
    from racer_real.serving.backend import load_backend
    from racer_real.serving.protocol import StepRequest
    from racer_real.training.data import instruction_for

    backend = load_backend(checkpoint_dir)
    field = trained_instruction_field(checkpoint_dir)

    def predict(episode: Episode, index: int) -> Waypoint:
        step = episode.steps[index - 1]
        instruction = instruction_for(step, episode.goal, field)
        reply = backend.step(StepRequest(request_id=f"{episode.episode_id}:{index}", session=episode.episode_id,
                                         deadline_s=math.inf, goal=episode.goal, prev_instruction="",
                                         operator_instruction=instruction, observation=step.observation))
        if reply.waypoint is None:
            raise ConfigError(f"{checkpoint_dir} answered no waypoint for {episode.episode_id} keyframe {index} "
                              "(it asked for help): --mistakes-from needs a checkpoint whose actor answers")
        return reply.waypoint

    return predict

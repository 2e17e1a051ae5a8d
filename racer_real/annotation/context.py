"""What the annotators know about each step: states, the action to describe, phase, objects.

Shared by the template composer and the LLM backend, so both describe the same thing. A step's
instruction is about the action taken *from* it; on a perturbation step that action is a
mistake, so the instruction describes the expert action it replaced (`meta.expert_action`).
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np

from racer_real.contracts import Waypoint
from racer_real.dataset import Episode, SceneObject, TransitionType
from racer_real.dataset.schema import waypoint_from_json
from racer_real.language.heuristic import TransitionChange, describe_change, join_clauses, robot_state_description

APPROACH_ABOVE_M = 0.06  # a move down ending higher than this above its target is an alignment
Z_WEIGHT = 0.5  # target search: height differences count half (approach poses hover above their target)


@dataclasses.dataclass(frozen=True, kw_only=True)
class StepContext:
    index: int
    transition_type: TransitionType
    status: str  # start | expert | failure | recovering | catastrophic | done
    state: Waypoint  # where the gripper is at this step (collision flag of the action that led here)
    action: Waypoint | None  # the action to describe (the expert's on perturbation steps)
    change: TransitionChange | None
    phase: str  # align | approach | grasp | lift | carry | release | retreat | press | back_off | pull | rotate |
    # reposition | help | done
    failure_reason: str
    robot_state: str  # the past-tense sentence about the previous step (the supervisor prompt's)
    target: SceneObject | None
    held: SceneObject | None


def heuristic_text(change: TransitionChange | None, status: str) -> str:
    """The imperative heuristic description of the step's action ("move down significantly and ...")."""
    if status == "catastrophic":
        return "stop, the scene is beyond recovery"
    if change is None:
        return "stay, the task is done"
    clauses = change.imperative_clauses() or ["stay in place"]
    text = join_clauses(clauses)
    if change.collision_changed:
        text += " allowing collisions" if change.collision_after_ignored else " avoiding collisions"
    return text


def goal_objects(goal: str, objects: tuple[SceneObject, ...]) -> tuple[SceneObject, ...]:
    words = " " + " ".join(re.findall(r"[a-z0-9]+", goal.lower())) + " "
    named = tuple(o for o in objects if f" {' '.join(re.findall(r'[a-z0-9]+', o.name.lower()))} " in words)
    return named or objects


def nearest(position: np.ndarray, objects, exclude: SceneObject | None = None) -> SceneObject | None:
    best, best_d = None, np.inf
    for o in objects:
        if exclude is not None and o.name == exclude.name:
            continue
        d = np.asarray(o.position, dtype=float) - position
        d[2] *= Z_WEIGHT
        if np.linalg.norm(d) < best_d:
            best, best_d = o, float(np.linalg.norm(d))
    return best


def _phase(change: TransitionChange, holding: bool, gripper_closed_task: bool, held: SceneObject | None) -> str:
    main = max(change.movements, key=lambda m: m.distance_m).direction if change.movements else None
    if holding and held is not None and ("drawer" in held.name or "handle" in held.shape) and main is not None:
        return "pull"  # the drawer expert lets go at the end of the pull: still a pull
    # Closing the fingers for a press is getting the pads ready, not a grasp: the move decides.
    if change.gripper_changed and not (gripper_closed_task and not change.gripper_after_open):
        return "release" if change.gripper_after_open else "grasp"
    if holding and held is not None:
        return "lift" if main == "up" else "carry"
    if main is None:
        return "rotate" if change.rotated else "align"
    if gripper_closed_task:
        return {"down": "press", "up": "back_off"}.get(main, "align")
    return {"down": "approach", "up": "retreat"}.get(main, "align")


def _described_action(step) -> Waypoint | None:
    """The action a step's instruction is about: on a perturbation step, the expert's it replaced."""
    if step.transition_type is TransitionType.PERTURBATION and "expert_action" in step.meta:
        return waypoint_from_json(step.meta["expert_action"])
    return step.action


def step_contexts(episode: Episode, objects: tuple[SceneObject, ...]) -> list[StepContext]:
    targets = goal_objects(episode.goal, objects)
    # No action ever opens the gripper (pressing buttons, pushing a drawer shut): the fingers close
    # on the way to the first target without grasping it, and nothing is ever held.
    actions = [_described_action(s) for s in episode.steps]
    closed_gripper_task = all(a is None or not a.gripper_open for a in actions)
    contexts: list[StepContext] = []
    held: SceneObject | None = None
    prev_state: Waypoint | None = None
    for i, step in enumerate(episode.steps):
        collided = episode.steps[i - 1].action.ignore_collision if i > 0 and episode.steps[i - 1].action else False
        state = Waypoint.from_pose(step.X_BaseEE, step.gripper_open, collided)
        action = actions[i]
        prev_type = episode.steps[i - 1].transition_type if i > 0 else None
        if step.transition_type is TransitionType.CATASTROPHIC:
            status = "catastrophic"
        elif action is None:
            status = "done"
        elif step.failure_reason or prev_type is TransitionType.PERTURBATION:
            status = "failure"
        elif prev_type is TransitionType.INTERMEDIATE:
            status = "recovering"
        else:
            status = "start" if i == 0 else "expert"
        if step.gripper_open:
            held = None
        change = describe_change(state, action) if action is not None else None
        holding = not step.gripper_open and held is not None
        if status in ("catastrophic", "done"):
            phase, target = ("help" if status == "catastrophic" else "done"), held or nearest(state.position, targets)
        else:
            phase = _phase(change, holding, closed_gripper_task, held)
            target = nearest(action.position, targets, exclude=held if phase in ("carry", "release") else None)
            if phase in ("lift", "pull"):
                target = held
            if phase in ("approach", "press") and target is not None and \
                    action.position[2] > target.position[2] + APPROACH_ABOVE_M:
                phase = "align"  # still well above the target: lining up, not reaching it yet
            if step.transition_type is TransitionType.INTERMEDIATE or (phase == "release" and not holding):
                phase = "reposition"  # backing off to try again, whatever the motion's direction
        # Only executed expert actions change what is held: a perturbation step describes the expert's
        # action, but the mistake was executed instead.
        if phase == "grasp" and not closed_gripper_task and step.transition_type is not TransitionType.PERTURBATION:
            held = target
        contexts.append(StepContext(
            index=i, transition_type=step.transition_type, status=status, state=state, action=action, change=change,
            phase=phase, failure_reason=step.failure_reason, target=target, held=held if holding or phase == "grasp"
            else None, robot_state=robot_state_description(prev_state, state) if prev_state is not None else ""))
        prev_state = state
    return contexts

"""Synthetic annotated episodes (no simulator needed) and a tiny random LLaVA-NeXT checkpoint."""

from __future__ import annotations

import numpy as np
import torch

from racer_real.contracts import CameraIntrinsics, Waypoint
from racer_real.dataset.schema import (Episode, EpisodeInfo, ImageSource, Instructions, SceneObject, Step,
                                       TransitionType)
from racer_real.language.heuristic import describe_change, failure_reason, join_clauses

_DOWN = np.array([1.0, 0.0, 0.0, 0.0])  # gripper pointing down (x, y, z, w)
_COLOURS = {"red": (220, 30, 30), "blue": (30, 60, 220)}
_H, _W = 48, 80


def _image(obj_xy: tuple[float, float], colour: str, ee: Waypoint) -> np.ndarray:
    """A top-down cartoon: the object as a square, the gripper as a grey (open) or black (closed) dot."""
    img = np.full((_H, _W, 3), 200, np.uint8)
    def px(x, y):
        return int(np.clip((x - 0.2) / 0.6 * (_H - 1), 0, _H - 1)), int(np.clip((y + 0.4) / 0.8 * (_W - 1), 0, _W - 1))
    r, c = px(*obj_xy)
    img[max(r - 4, 0):r + 4, max(c - 4, 0):c + 4] = _COLOURS[colour]
    r, c = px(ee.position[0], ee.position[1])
    img[max(r - 2, 0):r + 2, max(c - 2, 0):c + 2] = (120, 120, 120) if ee.gripper_open else (0, 0, 0)
    return img


def _step(wp_state: Waypoint, action: Waypoint | None, image: np.ndarray, **labels) -> Step:
    return Step(images=ImageSource.from_arrays(image, np.ones(image.shape[:2], np.float32)),
                intrinsics=CameraIntrinsics.from_fov(_W, _H, 87.0), X_BaseCamera=np.eye(4),
                joint_positions=np.zeros(7), X_BaseEE=wp_state.pose(), gripper_width_m=0.08 if wp_state.gripper_open
                else 0.0, gripper_open=wp_state.gripper_open, timestamp_s=0.0, action=action, **labels)


def _instruction(before: Waypoint, after: Waypoint, colour: str, reason: str | None) -> Instructions:
    change = describe_change(before, after)
    clauses = change.imperative_clauses() or ["hold still"]
    simple = clauses[0].capitalize() + "."
    rich_nfa = f"{join_clauses(clauses).capitalize()} towards the {colour} block."
    rich = f"{reason} {rich_nfa}" if reason else rich_nfa
    return Instructions(heuristic=change.sentence(), simple=simple, rich=rich, rich_no_failure_analysis=rich_nfa)


def make_episode(seed: int, perturb: bool = False, catastrophic: bool = False, episode_id: str = "") -> Episode:
    rng = np.random.default_rng(seed)
    colour = ["red", "blue"][seed % 2]
    obj = (float(rng.uniform(0.35, 0.65)), float(rng.uniform(-0.25, 0.25)))
    wps = [Waypoint(position=[0.4, 0.0, 0.4], quat_xyzw=_DOWN, gripper_open=True, ignore_collision=False),
           Waypoint(position=[obj[0], obj[1], 0.2], quat_xyzw=_DOWN, gripper_open=True, ignore_collision=False),
           Waypoint(position=[obj[0], obj[1], 0.05], quat_xyzw=_DOWN, gripper_open=False, ignore_collision=False),
           Waypoint(position=[obj[0], obj[1], 0.25], quat_xyzw=_DOWN, gripper_open=False, ignore_collision=False)]
    # (state, action, transition type, failure reason of the state, what the instruction asked for)
    plan = [(wps[0], wps[1], TransitionType.EXPERT, "", wps[1])]
    state = wps[1]
    if perturb:
        wrong = Waypoint(position=wps[2].position + [0.0, 0.06, 0.03], quat_xyzw=_DOWN, gripper_open=False,
                         ignore_collision=False)
        plan.append((state, wrong, TransitionType.PERTURBATION, "", wps[2]))
        reason = failure_reason(wrong, wps[2])
        if catastrophic:
            plan.append((wrong, None, TransitionType.CATASTROPHIC, "The block was knocked off the table.", None))
            return _episode(plan, colour, obj, episode_id)
        plan.append((wrong, wps[2], TransitionType.RECOVERY, reason, wps[2]))
        state = wps[2]
    else:
        plan.append((state, wps[2], TransitionType.EXPERT, "", wps[2]))
        state = wps[2]
    plan.append((state, wps[3], TransitionType.EXPERT, "", wps[3]))
    plan.append((wps[3], None, TransitionType.EXPERT, "", None))
    return _episode(plan, colour, obj, episode_id)


def _episode(plan, colour, obj, episode_id) -> Episode:
    steps = []
    for state, action, kind, reason, intended in plan:
        instructions = _instruction(state, intended, colour, reason or None) if intended is not None else Instructions()
        steps.append(_step(state, action, _image(obj, colour, state), transition_type=kind, failure_reason=reason,
                           instructions=instructions))
    info = EpisodeInfo(task="pick_block", goal=f"pick up the {colour} block",
                       scene_objects=(SceneObject(name=f"{colour} block", colour=colour, shape="cube",
                                                  position=(obj[0], obj[1], 0.02)),))
    return Episode(info=info, steps=tuple(steps), episode_id=episode_id)



"""Keyframes from dense streams (the PerAct heuristic) and the crucial keyframes RACER perturbs.

`discover_keyframes` follows PerAct / RVT's `keypoint_discovery`: a frame is a keyframe when the
gripper open state changes, when it is the last frame, or when the arm has stopped (all joint
velocities below 0.1 rad/s, gripper steady over the neighbouring frames) with a 4-frame
cooldown after each stop; a keyframe right before the last one is dropped.

`find_crucial_keyframes` follows the public RACER data-generation rules on a keyframe list whose
element 0 is the start pose: grasp = open -> closed; place = closed -> open, a keyframe followed
by a pure rotation (same position within 0.03 m, different orientation), or the last keyframe;
alignment = the earlier keyframes on the approach line (within 0.03 m) of a grasp or place.
Grasps and places alternate, starting with a grasp.
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Sequence

import numpy as np

from racer_real.contracts import SceneBounds, Waypoint


def discover_keyframes(gripper_open: Sequence[bool], joint_velocities: np.ndarray, stopping_delta: float = 0.1,
                       cooldown_frames: int = 4) -> list[int]:
    """Indices of the keyframes of a dense stream of T frames (`joint_velocities` is (T, 7) rad/s)."""
    gripper_open = [bool(g) for g in gripper_open]
    velocities = np.asarray(joint_velocities, dtype=float)
    n = len(gripper_open)
    if velocities.shape[0] != n:
        raise ValueError(f"{n} gripper states but {velocities.shape[0]} velocity rows")
    keyframes: list[int] = []
    stopped_buffer = 0
    for i in range(n):
        # PerAct indexes i-1 and i-2 without clamping (wrapping to the end at i < 2); clamp instead.
        steady = i < n - 2 and (gripper_open[i] == gripper_open[i + 1] == gripper_open[max(0, i - 1)]
                                and gripper_open[max(0, i - 2)] == gripper_open[max(0, i - 1)])
        stopped = (stopped_buffer <= 0 and bool(np.all(np.abs(velocities[i]) <= stopping_delta))
                   and i != n - 2 and steady)
        stopped_buffer = cooldown_frames if stopped else stopped_buffer - 1
        changed = i > 0 and gripper_open[i] != gripper_open[i - 1]
        if i != 0 and (changed or i == n - 1 or stopped):
            keyframes.append(i)
    if len(keyframes) > 1 and keyframes[-1] - 1 == keyframes[-2]:
        keyframes.pop(-2)
    return keyframes


class CrucialKind(str, enum.Enum):
    ALIGNMENT = "alignment"  # moving above / in front of the target before the approach
    GRASP = "grasp"  # closing the gripper on the object
    PLACE = "place"  # releasing it, or the final pose / the pose before a pure rotation


@dataclasses.dataclass(frozen=True, kw_only=True)
class CrucialKeyframe:
    index: int  # into the keyframe list (0 = start pose, never crucial)
    kind: CrucialKind
    reason: str
    target_index: int | None = None  # alignment: the grasp / place it lines up for
    reference_index: int | None = None  # grasp / place: the alignment keyframe its perturbation interpolates toward
    alignment_indices: tuple[int, ...] = ()  # grasp / place: every keyframe on its approach line


@dataclasses.dataclass(frozen=True, kw_only=True)
class CrucialRules:
    same_position_m: float = 0.03  # "pure rotation": next keyframe within this distance...
    same_rotation: float = 0.03  # ...and its quaternion differs by at least this (Euclidean, sign-free)
    approach_line_m: float = 0.03  # alignment keyframes lie within this distance of the approach line


def _quat_distance(q1: np.ndarray, q2: np.ndarray) -> float:
    return float(min(np.linalg.norm(q1 - q2), np.linalg.norm(q1 + q2)))


def _distance_to_line(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    direction = b - a
    length = np.linalg.norm(direction)
    if length < 1e-12:
        return float(np.linalg.norm(p - a))
    return float(np.linalg.norm(np.cross(direction, p - a)) / length)


def find_crucial_keyframes(keyframes: Sequence[Waypoint], rules: CrucialRules = CrucialRules(),
                           bounds: SceneBounds | None = None) -> list[CrucialKeyframe]:
    """The keyframes to perturb, in order. Keyframes outside `bounds` are skipped, as in RACER."""
    n = len(keyframes)
    used: set[int] = set()
    grasps: set[int] = set()
    found: list[CrucialKeyframe] = []
    want_grasp = True

    def pure_rotation_next(i: int) -> bool:
        if i + 1 >= n:
            return False
        a, b = keyframes[i], keyframes[i + 1]
        return (np.linalg.norm(a.position - b.position) < rules.same_position_m
                and _quat_distance(a.quat_xyzw, b.quat_xyzw) >= rules.same_rotation)

    def alignment_steps(i: int) -> list[int]:
        first = i - 1
        for j in range(i - 1, 0, -1):  # walk back while on the line from the earliest one to keyframe i
            if _distance_to_line(keyframes[j].position, keyframes[first].position,
                                 keyframes[i].position) < rules.approach_line_m:
                first = j
            else:
                break
        steps = []
        for j in range(i - 1, first - 1, -1):
            if j in used or j == 0:
                break
            steps.append(j)
        return steps[::-1]

    for i in range(1, n):
        w = keyframes[i]
        if bounds is not None and not bounds.contains(w.position):
            continue
        closing = keyframes[i - 1].gripper_open and not w.gripper_open
        opening = not keyframes[i - 1].gripper_open and w.gripper_open
        if want_grasp and closing:
            kind, reason = CrucialKind.GRASP, "gripper closes"
        elif not want_grasp and (pure_rotation_next(i) or opening or i == n - 1):
            kind = CrucialKind.PLACE
            reason = ("next keyframe is a pure rotation" if pure_rotation_next(i)
                      else "gripper opens" if opening else "last keyframe")
        else:
            continue
        want_grasp = kind is CrucialKind.PLACE
        used.add(i)
        if kind is CrucialKind.GRASP:
            grasps.add(i)
        aligned = alignment_steps(i)
        reference = aligned[0] if aligned else None
        if aligned:
            found.append(CrucialKeyframe(index=aligned[0], kind=CrucialKind.ALIGNMENT,
                                         reason=f"first keyframe on the approach line of the {kind.value}",
                                         target_index=i))
            used.update(aligned)
        elif kind is CrucialKind.PLACE and i - 1 in grasps:
            reference = i - 1  # e.g. pulling a drawer: the place interpolates back toward the grasp
        elif kind is CrucialKind.GRASP:
            continue  # RACER only perturbs a grasp it can pull back toward an alignment point
        if reference is not None:
            found.append(CrucialKeyframe(index=i, kind=kind, reason=reason, reference_index=reference,
                                         alignment_indices=tuple(aligned)))
    return found

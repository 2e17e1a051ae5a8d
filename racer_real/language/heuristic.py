"""Heuristic language: template descriptions of how the end effector changed between two poses.

This module is the one source of truth for the words the toolkit uses about motion: the
direction table, the paper's thresholds, the robot-state description that goes into the
supervisor's prompt, and the failure reasons found by comparing an executed action with the
expert's. Annotation, the supervisor and evaluation all import it.

Directions are named from the front camera's view, as the public RACER code does: the camera
stands on the base's +X side looking back at the robot, so +X (towards the camera) is
"backward", -X "forward", and the robot's +Y (its left) appears on the image's right.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial.transform import Rotation

from racer_real.contracts import ArmState, Observation, Waypoint
from racer_real.errors import ConfigError

# (name, axis, sign): the named direction is a motion along sign * axis of the base frame.
DIRECTIONS: tuple[tuple[str, int, int], ...] = (
    ("backward", 0, +1),
    ("forward", 0, -1),
    ("right", 1, +1),
    ("left", 1, -1),
    ("up", 2, +1),
    ("down", 2, -1),
)
DIRECTION_NAMES: tuple[str, ...] = tuple(name for name, _, _ in DIRECTIONS)
OPPOSITE: dict[str, str] = {"backward": "forward", "forward": "backward", "right": "left",
                            "left": "right", "up": "down", "down": "up"}
A_LITTLE = "a little"
SIGNIFICANTLY = "significantly"
_AXIS_NAMES = ("x", "y", "z")
_EPS = 1e-9  # so that a change of exactly a threshold (0.30 - 0.25 m) is not lost to rounding


@dataclasses.dataclass(frozen=True, kw_only=True)
class LanguageThresholds:
    """When a change is worth a word, and which word (the paper's values by default)."""

    small_m: float = 0.01  # below this a translation along an axis is not mentioned
    large_m: float = 0.05  # at or above this it is "significantly", between the two "a little"
    small_deg: float = 5.0  # below this the gripper "didn't rotate"
    large_deg: float = 20.0  # at or above this a rotation is "significantly"
    axis_share: float = 0.9  # name the rotation axis when one component holds this share of the rotation vector

    def __post_init__(self):
        if not 0 < self.small_m < self.large_m:
            raise ConfigError(f"need 0 < small_m < large_m, got {self.small_m} and {self.large_m}")
        if not 0 < self.small_deg < self.large_deg:
            raise ConfigError(f"need 0 < small_deg < large_deg, got {self.small_deg} and {self.large_deg}")
        if not 0.5 < self.axis_share <= 1.0:
            raise ConfigError(f"axis_share must lie in (0.5, 1], got {self.axis_share}")


DEFAULT_THRESHOLDS = LanguageThresholds()


@dataclasses.dataclass(frozen=True, kw_only=True)
class Movement:
    """A translation along one named direction."""

    direction: str  # one of DIRECTION_NAMES
    magnitude: str  # A_LITTLE or SIGNIFICANTLY
    distance_m: float  # always positive


@dataclasses.dataclass(frozen=True, kw_only=True)
class RotationChange:
    angle_deg: float  # geodesic angle of the relative rotation
    magnitude: str | None  # None below the small threshold
    axis: str | None  # "x", "y" or "z" of the gripper frame when one axis dominates

    def phrase(self, verb: str = "rotated") -> str:
        words = [verb, "the gripper", self.magnitude or ""]
        if self.axis:
            words.append(f"about its {self.axis}-axis")
        return " ".join(w for w in words if w)


@dataclasses.dataclass(frozen=True, kw_only=True)
class TransitionChange:
    """What changed between two end-effector states, already quantised into words."""

    movements: tuple[Movement, ...]
    rotation: RotationChange
    gripper_before_open: bool
    gripper_after_open: bool
    collision_before_ignored: bool
    collision_after_ignored: bool

    @property
    def moved(self) -> bool:
        return bool(self.movements)

    @property
    def rotated(self) -> bool:
        return self.rotation.magnitude is not None

    @property
    def gripper_changed(self) -> bool:
        return self.gripper_before_open != self.gripper_after_open

    @property
    def collision_changed(self) -> bool:
        return self.collision_before_ignored != self.collision_after_ignored

    @property
    def changed(self) -> bool:
        return self.moved or self.rotated or self.gripper_changed or self.collision_changed

    @property
    def directions(self) -> frozenset[str]:
        return frozenset(m.direction for m in self.movements)

    def past_clauses(self) -> list[str]:
        """Clauses in the past tense: "moved up a little", "didn't rotate the gripper", ..."""
        clauses = ["moved " + _join_movements(self.movements) if self.movements else "didn't move its gripper"]
        clauses.append(self.rotation.phrase("rotated") if self.rotated else "didn't rotate the gripper")
        if self.gripper_changed:
            clauses.append("opened the gripper" if self.gripper_after_open else "closed the gripper")
        else:
            clauses.append("kept the gripper open" if self.gripper_after_open else "kept the gripper closed")
        return clauses

    def imperative_clauses(self) -> list[str]:
        """The same change as commands, leaving out what stays the same: "move up a little", ..."""
        clauses = []
        if self.movements:
            clauses.append("move " + _join_movements(self.movements))
        if self.rotated:
            clauses.append(self.rotation.phrase("rotate"))
        if self.gripper_changed:
            clauses.append("open the gripper" if self.gripper_after_open else "close the gripper")
        return clauses

    def sentence(self) -> str:
        """The robot-state description of the supervisor's prompt (one sentence, ends with a period)."""
        text = "Then the robot " + join_clauses(self.past_clauses())
        if self.collision_changed:
            text += (" by planning a motion path that allows collisions" if self.collision_after_ignored
                     else " by planning a motion path that avoids any collision")
        return text + "."


def join_clauses(clauses: list[str]) -> str:
    """["a"] -> "a"; ["a", "b"] -> "a and b"; ["a", "b", "c"] -> "a, b, and c"."""
    if not clauses:
        return ""
    if len(clauses) == 1:
        return clauses[0]
    if len(clauses) == 2:
        return f"{clauses[0]} and {clauses[1]}"
    return ", ".join(clauses[:-1]) + ", and " + clauses[-1]


def _join_movements(movements: tuple[Movement, ...]) -> str:
    return join_clauses([f"{m.direction} {m.magnitude}" for m in movements])


def as_waypoint(state: Waypoint | Observation | ArmState, ignore_collision: bool = False) -> Waypoint:
    """A state as a Waypoint; observations and arm states carry no collision flag, so pass it."""
    if isinstance(state, Waypoint):
        return state
    if isinstance(state, (Observation, ArmState)):
        return Waypoint.from_pose(np.asarray(state.X_BaseEE, dtype=float), state.gripper_open, ignore_collision)
    raise TypeError(f"expected a Waypoint, Observation or ArmState, got {type(state).__name__}")


def quantise_translation(delta_m: np.ndarray, thresholds: LanguageThresholds = DEFAULT_THRESHOLDS
                         ) -> tuple[Movement, ...]:
    """Named movements for a base-frame translation, in the order of DIRECTIONS."""
    delta_m = np.asarray(delta_m, dtype=float).reshape(3)
    movements = []
    for name, axis, sign in DIRECTIONS:
        along = sign * delta_m[axis]
        if along >= thresholds.small_m - _EPS:
            magnitude = SIGNIFICANTLY if along >= thresholds.large_m - _EPS else A_LITTLE
            movements.append(Movement(direction=name, magnitude=magnitude, distance_m=float(along)))
    return tuple(movements)


def quantise_rotation(R_before: np.ndarray, R_after: np.ndarray,
                      thresholds: LanguageThresholds = DEFAULT_THRESHOLDS) -> RotationChange:
    """The rotation from one gripper orientation to another, measured in the first gripper's frame."""
    rotvec = Rotation.from_matrix(np.asarray(R_before).T @ np.asarray(R_after)).as_rotvec()
    angle_deg = float(np.degrees(np.linalg.norm(rotvec)))
    if angle_deg < thresholds.small_deg - _EPS:
        return RotationChange(angle_deg=angle_deg, magnitude=None, axis=None)
    magnitude = SIGNIFICANTLY if angle_deg >= thresholds.large_deg - _EPS else A_LITTLE
    share = np.abs(rotvec) / np.linalg.norm(rotvec)
    axis = _AXIS_NAMES[int(np.argmax(share))] if share.max() >= thresholds.axis_share else None
    return RotationChange(angle_deg=angle_deg, magnitude=magnitude, axis=axis)


def describe_change(before: Waypoint, after: Waypoint,
                    thresholds: LanguageThresholds = DEFAULT_THRESHOLDS) -> TransitionChange:
    """Quantise the change from `before` to `after` (both end-effector waypoints in the base frame)."""
    return TransitionChange(
        movements=quantise_translation(after.position - before.position, thresholds),
        rotation=quantise_rotation(before.pose()[:3, :3], after.pose()[:3, :3], thresholds),
        gripper_before_open=before.gripper_open, gripper_after_open=after.gripper_open,
        collision_before_ignored=before.ignore_collision, collision_after_ignored=after.ignore_collision)


INVALID_ACTION_DESCRIPTION = "The robot could not execute the previous action."


def robot_state_description(prev_state: Waypoint | Observation | ArmState | None,
                            curr_state: Waypoint | Observation | ArmState | None, *,
                            prev_ignore_collision: bool = False, curr_ignore_collision: bool = False,
                            thresholds: LanguageThresholds = DEFAULT_THRESHOLDS) -> str:
    """The sentence the supervisor's prompt carries about the last step.

    States are what the robot reached before and after the last action; the collision flags
    (only used for Observation / ArmState inputs) are those of the actions that led there.
    A missing state means the action could not be executed.
    """
    if prev_state is None or curr_state is None:
        return INVALID_ACTION_DESCRIPTION
    before = as_waypoint(prev_state, prev_ignore_collision)
    after = as_waypoint(curr_state, curr_ignore_collision)
    return describe_change(before, after, thresholds).sentence()


@dataclasses.dataclass(frozen=True, kw_only=True)
class FailureAnalysis:
    """How an executed action differs from the expert's action at the same step."""

    offsets: tuple[Movement, ...]  # where the executed pose lies relative to the expert's
    rotation: RotationChange  # from the expert orientation to the executed one
    gripper_open_executed: bool
    gripper_open_expert: bool
    correction: TransitionChange  # what would bring the executed state to the expert's

    @property
    def gripper_wrong(self) -> bool:
        return self.gripper_open_executed != self.gripper_open_expert

    @property
    def is_failure(self) -> bool:
        return bool(self.offsets) or self.rotation.magnitude is not None or self.gripper_wrong

    def reason(self) -> str | None:
        """One sentence, e.g. "The gripper ended up a little too far left and is rotated
        significantly about its z-axis."; None when the action matches the expert's."""
        if not self.is_failure:
            return None
        parts = []
        if self.offsets:
            parts.append("ended up " + join_clauses([f"{m.magnitude} too far {m.direction}" for m in self.offsets]))
        if self.rotation.magnitude is not None:
            axis = f" about its {self.rotation.axis}-axis" if self.rotation.axis else ""
            parts.append(f"is rotated {self.rotation.magnitude}{axis}")
        if self.gripper_wrong:
            parts.append("is open where it should be closed" if self.gripper_open_executed
                         else "is closed where it should be open")
        return "The gripper " + join_clauses(parts) + "."


def failure_analysis(executed: Waypoint, expert: Waypoint,
                     thresholds: LanguageThresholds = DEFAULT_THRESHOLDS) -> FailureAnalysis:
    """Compare the action the robot took with the expert's action for the same step."""
    return FailureAnalysis(
        offsets=quantise_translation(executed.position - expert.position, thresholds),
        rotation=quantise_rotation(expert.pose()[:3, :3], executed.pose()[:3, :3], thresholds),
        gripper_open_executed=executed.gripper_open, gripper_open_expert=expert.gripper_open,
        correction=describe_change(executed, expert, thresholds))


def failure_reason(executed: Waypoint, expert: Waypoint,
                   thresholds: LanguageThresholds = DEFAULT_THRESHOLDS) -> str | None:
    return failure_analysis(executed, expert, thresholds).reason()

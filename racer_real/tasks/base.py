"""The task interface: scene, variations, success predicate and scripted expert, for one task."""

from __future__ import annotations

import abc
import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from racer_real.contracts import Waypoint
from racer_real.dataset.schema import SceneObject  # what the language side may say about an object

if TYPE_CHECKING:
    from racer_real.station.station import DrakeStation


@dataclasses.dataclass(frozen=True, kw_only=True)
class Variation:
    """One instance of a task's goal: which object/target, and the goal text shown to the policy."""

    task: str
    index: int
    goal: str  # e.g. "open the top drawer"
    target: tuple[str, ...]  # the named targets, e.g. ("top",) or ("apple", "blue bowl") or ("red", "blue")


@dataclasses.dataclass(frozen=True, kw_only=True)
class GoalChange:
    """The paper's goal-change protocol: after `after_keyframe` the goal becomes `new`."""

    original: Variation
    new: Variation
    after_keyframe: int
    utterance: str  # what the operator says, e.g. "No, I changed my mind, open the middle drawer instead."


class Task(abc.ABC):
    """A station task. Subclasses add their bodies to the plant once, then are reset per episode."""

    name: str = ""
    description: str = ""

    @abc.abstractmethod
    def variations(self) -> list[Variation]:
        """Every goal variation of the task, in a stable order."""

    @abc.abstractmethod
    def add_to_plant(self, plant, parser) -> None:
        """Add the task's bodies and joints to the (unfinalised) plant."""

    @abc.abstractmethod
    def reset(self, station: "DrakeStation", variation: Variation, rng: np.random.Generator) -> None:
        """Place the objects for a new episode (randomised by `rng`) in the station's context."""

    @abc.abstractmethod
    def success(self, station: "DrakeStation", variation: Variation) -> bool:
        """Whether the goal is achieved in the station's current state."""

    @abc.abstractmethod
    def expert(self, station: "DrakeStation", variation: Variation) -> list[Waypoint]:
        """Keyframe waypoints that achieve the goal from the current state (planned from ground truth)."""

    @abc.abstractmethod
    def scene_objects(self, station: "DrakeStation") -> list[SceneObject]:
        """The objects in the scene, for language annotation."""

    def goal_change(self, variation: Variation, rng: np.random.Generator) -> GoalChange:
        """A different variation of the same kind and the keyframe after which the goal switches."""
        others = [v for v in self.variations() if v.target != variation.target]
        new = others[int(rng.integers(len(others)))]
        return GoalChange(original=variation, new=new, after_keyframe=1,
                          utterance=f"No, I changed my mind, {new.goal} instead.")

    def acted(self, station: "DrakeStation", keyframe: Waypoint) -> bool:
        """Whether the arm, at `keyframe` (one that acts on the scene: a grasp, a place, a press), did
        what it is there for. The evaluation's instructor asks for it again when not. True by default:
        where the pose says it all."""
        return True

    def loose_items(self, variation: Variation) -> tuple[str, ...]:
        """Bodies the expert's plan for `variation` is built around that a miss can knock over or drop
        (the item to pick). The evaluation's instructor replans when one lies elsewhere, out of the
        hand. None by default: drawers and buttons do not wander off."""
        return ()

    def holding(self, station: "DrakeStation", body: str) -> bool:
        """The closed hand holds `body`: the fingers stopped on something and it is between them (its
        centre within 3 cm of the hand's axis; the hand may grip it above its centre)."""
        state = station.arm.get_state()
        p = station.body_pose(body)[:3, 3]
        return (not state.gripper_open and state.gripper_width_m > 0.01
                and np.linalg.norm(p[:2] - state.X_BaseEE[:2, 3]) < 0.03)

    def on_step(self, station: "DrakeStation") -> None:
        """Called every simulation step (e.g. to record button presses); cheap by default."""

    def monitors_steps(self) -> bool:
        return False

"""Who moves the arm while an episode is recorded: the `Operator` interface of the recorder.

The recording protocol (protocol.py) is one piece of code for the twin and for a real arm; it
only ever asks an operator to lay out a scene, demonstrate keyframes, replay a recorded
keyframe, bring the arm to a proposed pose and say whether the task succeeded. In the twin a
scripted operator does all of it (sim.py); on a real Panda a person does, through the terminal
console (console.py) with the arm in free-drive.
"""

from __future__ import annotations

import abc
import dataclasses
from collections.abc import Iterator

from racer_real.contracts import Observation, Waypoint
from racer_real.dataset import Domain, EpisodeInfo
from racer_real.errors import RacerError


@dataclasses.dataclass(frozen=True, kw_only=True)
class Keyframe:
    """A keyframe the arm reached: the action that took it there and what was observed there."""

    action: Waypoint  # the commanded waypoint (twin) or the pose the operator guided the arm to (real)
    observation: Observation


@dataclasses.dataclass(frozen=True, kw_only=True)
class SceneSpec:
    """The scene an episode starts from. A perturbation rollout asks for its demo's scene again."""

    task: str
    seed: int | None = None  # the twin lays out the same scene for the same seed
    variation: int | None = None  # None: drawn from the seed (twin) or the operator's choice (real)


class EpisodeAborted(RacerError):
    """The operator discarded the episode in progress (`retry`: and wants to record it again)."""

    def __init__(self, message: str, retry: bool = False):
        super().__init__(message)
        self.retry = retry


class OperatorQuit(RacerError):
    """The operator ended the recording session; episodes saved so far are kept."""


class Operator(abc.ABC):
    """Moves the arm and judges the outcome while the recorder writes steps.

    Every method may raise `EpisodeAborted` (the episode in progress is dropped) or
    `OperatorQuit` (the session ends); motion refusals (`UnreachableError`,
    `SafetyLimitError`) propagate unchanged.
    """

    domain: Domain

    @abc.abstractmethod
    def begin(self, scene: SceneSpec) -> EpisodeInfo:
        """Lay out (twin) or have the person restore (real) the scene, arm at its start pose;
        returns the episode's info (task, goal, variation, calibration reference, objects)."""

    @abc.abstractmethod
    def observe(self) -> Observation:
        """An observation of the station now."""

    @abc.abstractmethod
    def demonstrate(self) -> Iterator[Keyframe]:
        """The demo's keyframes, one as soon as the arm reaches it; ends when the demo is done."""

    @abc.abstractmethod
    def replay(self, waypoint: Waypoint) -> Observation:
        """The arm moves itself to a recorded keyframe; the observation there."""

    @abc.abstractmethod
    def guide(self, target: Waypoint, role: str) -> Keyframe:
        """Bring the arm to a proposed pose (`role`: "perturbation", "intermediate", "recovery");
        returns the pose actually reached as the action and the observation there."""

    @abc.abstractmethod
    def succeeded(self) -> bool:
        """Whether the task's goal is achieved now."""

    def status(self, text: str) -> None:
        """Tell the person what the recorder is doing (the twin has nobody to tell)."""

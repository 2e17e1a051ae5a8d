"""What the robot loop acts on: the Drake twin (`SimEnvironment`) or the real station
(`HardwareEnvironment`), behind one small interface."""

from __future__ import annotations

import abc
import logging
import uuid

import numpy as np

from racer_real.contracts import Arm, Camera, Observation
from racer_real.serving.protocol import SimEpisode

logger = logging.getLogger(__name__)


class Environment(abc.ABC):
    """An arm plus a way to observe the scene. `arm` is the `contracts.Arm` the loop commands."""

    arm: Arm

    @abc.abstractmethod
    def observe(self) -> Observation:
        """A fresh synchronised observation (camera frame + arm state + calibration)."""

    def success(self) -> bool | None:
        """The task predicate where one exists (the twin); None on hardware (the operator judges)."""
        return None

    def change_goal(self, text: str) -> None:
        """The operator changed the goal mid-episode; the twin judges success against the new goal."""

    def sim_episode(self) -> SimEpisode | None:
        """Request metadata for backends that rebuild the episode (the scripted expert); None on hardware."""
        return None

    @property
    def goal(self) -> str:
        """The episode's goal text at the start."""
        return ""


class SimEnvironment(Environment):
    """One episode of a task in a `DrakeStation` (already reset to its seed and variation)."""

    def __init__(self, station, episode_id: str | None = None):
        if station.task is None:
            raise ValueError("SimEnvironment needs a station built with task=NAME")
        self.station = station
        self.arm = station.arm
        self.episode_id = episode_id or uuid.uuid4().hex
        self._start_variation = station.variation

    def observe(self) -> Observation:
        return self.station.observe()

    def success(self) -> bool:
        return self.station.task_success()

    def change_goal(self, text: str) -> None:
        from racer_real.serving.expert_backend import variation_for_goal

        variation = variation_for_goal(self.station.task, text)
        if variation is None:
            logger.warning("the new goal %r names no variation of %s: success is still judged against %r",
                           text, self.station.task.name, self.station.variation.goal)
            return
        self.station.set_variation(variation)

    def sim_episode(self) -> SimEpisode:
        s = self.station
        return SimEpisode(episode_id=self.episode_id, task=s.task.name, seed=int(s.seed),
                          variation=int(self._start_variation.index))

    @property
    def goal(self) -> str:
        return self._start_variation.goal


class HardwareEnvironment(Environment):
    """The real Panda and D455; `X_BaseCamera` comes from the camera's calibration file."""

    def __init__(self, arm: Arm, camera: Camera, X_BaseCamera: np.ndarray, calibration_ref: str, goal: str):
        self.arm, self.camera = arm, camera
        self.X_BaseCamera = np.asarray(X_BaseCamera, dtype=float)
        self.calibration_ref = calibration_ref
        self._goal = goal

    def observe(self) -> Observation:
        frame = self.camera.capture()
        return Observation.from_parts(frame, self.arm.get_state(), self.X_BaseCamera, self.calibration_ref)

    @property
    def goal(self) -> str:
        return self._goal

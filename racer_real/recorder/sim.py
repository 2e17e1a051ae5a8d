"""The twin's stand-in for a person at the arm: a scripted operator driving the task expert.

`ScriptedOperator` implements the recorder's `Operator` with the Drake station: it lays out a
seeded scene, "demonstrates" by executing the task's expert keyframes, and goes to proposed
perturbed poses by executing them. Everything else (which steps are written, crucial keyframes,
perturbation sampling, recovery, filtering on success) is protocol.py, the code the real
recorder runs too.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Iterator

import numpy as np

from racer_real.contracts import Observation, Waypoint
from racer_real.dataset import Domain, EpisodeInfo, EpisodeStore
from racer_real.errors import ConfigError, RacerError
from racer_real.recorder.operator import Keyframe, Operator, SceneSpec
from racer_real.recorder.protocol import (META_KEY, MOTION_REFUSALS, RecorderConfig, record_demo,
                                          record_perturbations, scene_seed)

logger = logging.getLogger(__name__)


class DemoFailed(RacerError):
    """The expert did not succeed in any of the scenes tried for a demo."""


class ScriptedOperator(Operator):
    """Drives a `DrakeStation` as if a person guided it: the expert's keyframes, executed."""

    def __init__(self, station, domain: Domain | str = Domain.SIM):
        if station.task is None:
            raise ConfigError("the scripted operator needs a station built with a task (task=NAME)")
        self.station = station
        self.domain = Domain(domain)

    def begin(self, scene: SceneSpec) -> EpisodeInfo:
        s = self.station
        if scene.task != s.task.name:
            raise ConfigError(f"this station runs task {s.task.name!r}, not {scene.task!r}")
        s.reset(seed=scene.seed, variation=scene.variation)
        return EpisodeInfo(task=s.task.name, goal=s.variation.goal, variation=s.variation.index, domain=self.domain,
                           calibration_ref=s.domain.calibration_ref, seed=scene.seed,
                           scene_objects=tuple(s.task.scene_objects(s)))

    def observe(self) -> Observation:
        return self.station.observe()

    def demonstrate(self) -> Iterator[Keyframe]:
        for waypoint in self.station.expert_keyframes():
            yield Keyframe(action=waypoint, observation=self.replay(waypoint))

    def replay(self, waypoint: Waypoint) -> Observation:
        result = self.station.arm.execute(waypoint)
        if result.status.value != "reached":
            logger.debug("waypoint %s: %s (%.3f m off)", np.round(waypoint.position, 3).tolist(),
                         result.status.value, result.position_error_m)
        return self.station.observe()

    def guide(self, target: Waypoint, role: str) -> Keyframe:
        return Keyframe(action=target, observation=self.replay(target))

    def succeeded(self) -> bool:
        return self.station.task_success()


def _config(station, perturbations: int, config: RecorderConfig | None) -> RecorderConfig:
    """The recorder config with the twin's workspace as the perturbation bounds."""
    config = config or RecorderConfig()
    return dataclasses.replace(config, perturbations=perturbations,
                               perturbation=dataclasses.replace(config.perturbation, bounds=station.scenario.bounds))


def record_expert_episode(station, store: EpisodeStore, *, domain: Domain | str = "sim", perturbations: int = 0,
                          rng: np.random.Generator, config: RecorderConfig | None = None,
                          demo_index: int = 0, variation: int | None = None) -> str:
    """Record one expert demo of the station's task and `perturbations` failure-recovery rollouts
    of it (child episodes, `parent_id` = the demo). Returns the demo's episode id.

    All randomness comes from `rng` (one draw), so the same generator state records the same
    episodes; `variation` (default: drawn from the scene seed) changes the goal, not the scene.
    Raises `DemoFailed` when the expert fails `attempts_per_demo` scenes in a row."""
    config = _config(station, perturbations, config)
    operator = ScriptedOperator(station, domain)
    base_seed = int(rng.integers(2**31 - 1))
    task = station.task.name
    for attempt in range(config.attempts_per_demo):
        scene = SceneSpec(task=task, seed=scene_seed(base_seed, task, demo_index, attempt), variation=variation)
        try:
            demo_id = record_demo(operator, store, scene, demo_index=demo_index, attempt=attempt,
                                  perturbation_seed=base_seed)
        except MOTION_REFUSALS as e:  # the expert planned a pose the arm cannot reach in this scene
            logger.warning("%s demo %d, scene seed %d: %s", task, demo_index, scene.seed, e)
            demo_id = None
        if demo_id is not None:
            break
        logger.warning("%s demo %d: the expert failed scene seed %d; trying another", task, demo_index, scene.seed)
    else:
        raise DemoFailed(f"the {task} expert failed {config.attempts_per_demo} scenes in a row for demo "
                         f"{demo_index}: check the task with `python -m racer_real.station --task {task}`")
    if perturbations:
        record_perturbations(operator, store, store.load(demo_id), config, seed=base_seed, demo_index=demo_index)
    return demo_id


def resume_perturbations(station, store: EpisodeStore, demo_id: str, done_slots: set[int], *, perturbations: int,
                         config: RecorderConfig | None = None) -> dict:
    """Record the slots of an already stored demo that a killed run did not finish."""
    demo = store.load(demo_id)
    meta = demo.info.meta[META_KEY]
    operator = ScriptedOperator(station, demo.info.domain)
    return record_perturbations(operator, store, demo, _config(station, perturbations, config),
                                seed=int(meta["perturbation_seed"]), demo_index=int(meta["demo_index"]),
                                done_slots=done_slots)

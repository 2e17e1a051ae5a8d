"""`ScriptedExpertBackend`: the twin's **scripted expert** behind the policy-server interface.

This is not a learned model. It stands in for the supervisor + actor until trained checkpoints
exist, so `serve` + `run --sim` can be exercised end to end. It cannot see the robot's
simulator: it builds its *own* twin of the episode from the metadata a sim request carries
(`StepRequest.episode`: task, seed, variation). The same seed lays out the same scene, so the
expert's keyframes planned in the backend's twin are the ones the robot's twin needs.

Progress is read from the observation, not from what was served: the next keyframe is the one
after the last planned keyframe whose pose and gripper state the observed end effector matches.
So a reply lost in a dropped connection, a refused waypoint or a restarted server never makes
the expert skip or repeat a keyframe. When the goal text changes mid-episode (the operator's
"No, I changed my mind, ..."), the backend replays the keyframes the robot has reached in its twin,
switches the twin's variation and replans from there. An operator instruction is echoed in the
reply but cannot be followed: the expert keeps to its plan. Requests without sim metadata
(a real robot) get a `backend_error` saying so.
"""

from __future__ import annotations

import collections
import dataclasses
import logging
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from racer_real.config import load_dataclass, to_plain
from racer_real.contracts import Observation, Waypoint, matrix_to_quat_xyzw
from racer_real.dataset.schema import grasp_angle_deg
from racer_real.errors import ConfigError
from racer_real.serving.backend import PolicyBackend
from racer_real.serving.protocol import ACTION_CONVENTION, StepReply, StepRequest

logger = logging.getLogger(__name__)

BACKEND_KIND = "scripted_expert"


@dataclasses.dataclass(frozen=True, kw_only=True)
class ScriptedExpertConfig:
    """``backend.yaml`` of ``kind: scripted_expert``."""

    kind: str = BACKEND_KIND
    scenario: str | None = None  # station scenario YAML (relative to the checkpoint folder); None = the default
    reach_tolerance_m: float = 0.02  # an observed EE this close to a keyframe has reached it ...
    reach_tolerance_deg: float = 6.0  # ... (the twin's arm reaches within 1 cm / 3 deg)
    max_episodes: int = 16  # episode plans remembered (oldest forgotten first)

    def __post_init__(self):
        if self.kind != BACKEND_KIND:
            raise ConfigError(f"ScriptedExpertConfig needs kind {BACKEND_KIND!r}, got {self.kind!r}")
        if self.reach_tolerance_m <= 0 or self.reach_tolerance_deg <= 0 or self.max_episodes < 1:
            raise ConfigError("reach tolerances must be positive and max_episodes >= 1")


def variation_for_goal(task, text: str):
    """The task variation whose goal text occurs in `text` (e.g. in "No, I changed my mind, put the
    lemon in the blue bowl instead."), the longest such goal; None when none does."""
    text = text.lower()
    found = [v for v in task.variations() if v.goal.lower() in text]
    return max(found, key=lambda v: len(v.goal)) if found else None


def _acts_on_scene(keyframe: Waypoint, previous: Waypoint | None) -> bool:
    """The gripper opens or closes there, or it moves down into contact (collisions allowed)."""
    if previous is None:
        return False
    return keyframe.gripper_open != previous.gripper_open or (
        keyframe.ignore_collision and keyframe.position[2] < previous.position[2])


@dataclasses.dataclass
class _Plan:
    """One episode's expert plan in the backend's twin."""

    task: str
    seed: int
    variation: int  # index of the episode's original variation
    goal: str
    keyframes: list[Waypoint]
    next_index: int = 0
    reached_before: list[Waypoint] = dataclasses.field(default_factory=list)  # reached under earlier goals


class ScriptedExpertBackend(PolicyBackend):
    """Serves the scripted expert's next keyframe for sim episodes (see the module docstring)."""

    def __init__(self, config: ScriptedExpertConfig = ScriptedExpertConfig(), scenario_path: Path | None = None,
                 acted: Callable[[Waypoint], bool] | None = None):
        """`acted(keyframe)`: whether the robot's scene shows a reached keyframe that acts on it done
        (a press registered); only who watches the robot's own twin can say (the evaluation's
        instructor). None: the pose decides."""
        from racer_real.station import load_scenario

        self.config = config
        self._acted = acted
        self.scenario = load_scenario(scenario_path)
        self._twins: dict = {}  # task -> DrakeStation, built on first use
        self._plans: collections.OrderedDict[str, _Plan] = collections.OrderedDict()

    # ------------------------------------------------------------------------- PolicyBackend
    def handshake_info(self) -> dict:
        d455 = self.scenario.camera.d455
        bounds = self.scenario.bounds
        return {
            "model_ids": {"backend": BACKEND_KIND, "supervisor": "none: scripted expert (not a learned model)",
                          "actor": "none: scripted expert (not a learned model)"},
            "config": to_plain(self.config),
            "camera": {"width_px": d455.depth_width_px, "height_px": d455.depth_height_px},
            "scene_bounds": {"lower": list(bounds.lower), "upper": list(bounds.upper)},
            "action_convention": dict(ACTION_CONVENTION),
        }

    def step(self, request: StepRequest) -> StepReply:
        t0 = time.perf_counter()
        if request.episode is None:
            raise ConfigError("the scripted expert serves only sim episodes: the request carries no episode "
                              "metadata (task, seed, variation); run with --sim, or serve a trained checkpoint")
        plan = self._plan(request)
        goal_note = ""
        if request.goal != plan.goal:
            goal_note = self._change_goal(plan, request.goal)
            if goal_note.startswith("unknown"):
                return StepReply(assessment=goal_note, instruction="", ask_for_help=True, waypoint=None,
                                 timings_ms={"expert_ms": (time.perf_counter() - t0) * 1e3})
        self._advance(plan, request.observation)
        n = len(plan.keyframes)
        if plan.next_index >= n:
            return StepReply(assessment=f"the scripted expert has no keyframe left for {plan.goal!r} and the "
                             "episode has not ended: a human should look", instruction="", ask_for_help=True,
                             waypoint=None, timings_ms={"expert_ms": (time.perf_counter() - t0) * 1e3})
        waypoint = plan.keyframes[plan.next_index]
        instruction = request.operator_instruction or self._describe(request.observation, waypoint)
        assessment = (f"scripted expert, keyframe {plan.next_index + 1}/{n} of {plan.goal!r}"
                      + (f"; {goal_note}" if goal_note else "")
                      + ("; operator instructions are not followed by the scripted expert"
                         if request.operator_instruction else ""))
        return StepReply(assessment=assessment, instruction=instruction, ask_for_help=False, waypoint=waypoint,
                         timings_ms={"expert_ms": (time.perf_counter() - t0) * 1e3})

    def close(self) -> None:
        self._twins.clear()
        self._plans.clear()

    # ------------------------------------------------------------------------- plans
    def _twin(self, task: str):
        if task not in self._twins:
            from racer_real.station import DrakeStation

            logger.info("building the scripted expert's twin for %s", task)
            self._twins[task] = DrakeStation(self.scenario, task=task, seed=0)
        return self._twins[task]

    def _plan(self, request: StepRequest) -> _Plan:
        e = request.episode
        plan = self._plans.get(e.episode_id)
        if plan is not None:
            self._plans.move_to_end(e.episode_id)
            return plan
        twin = self._twin(e.task)
        twin.reset(seed=e.seed, variation=e.variation)
        plan = _Plan(task=e.task, seed=e.seed, variation=e.variation, goal=twin.variation.goal,
                     keyframes=list(twin.expert_keyframes()))
        self._plans[e.episode_id] = plan
        while len(self._plans) > self.config.max_episodes:
            self._plans.popitem(last=False)
        return plan

    def reached(self, obs: Observation, waypoint: Waypoint) -> bool:
        """The observed end effector has reached `waypoint` (pose within the tolerances, same gripper
        state); a grasp turned half a turn about the approach axis is the same grasp."""
        X = obs.X_BaseEE
        return bool(obs.gripper_open == waypoint.gripper_open
                    and np.linalg.norm(X[:3, 3] - waypoint.position) <= self.config.reach_tolerance_m
                    and grasp_angle_deg(matrix_to_quat_xyzw(X[:3, :3]), waypoint.quat_xyzw)
                    <= self.config.reach_tolerance_deg)

    def done(self, obs: Observation, waypoint: Waypoint, previous: Waypoint | None) -> bool:
        """The arm has reached `waypoint` (from `previous`) and, where the move acts on the scene and
        `acted` can tell, it happened."""
        if not self.reached(obs, waypoint):
            return False
        return self._acted is None or not _acts_on_scene(waypoint, previous) or self._acted(waypoint)

    def _advance(self, plan: _Plan, obs: Observation) -> None:
        """Move past the first keyframe from the current one that the observed arm has reached (never
        backwards, but for `acted` below). First, not furthest: plans revisit poses (above a button
        before and after pressing it), and jumping to the last visit would skip the press. Nor past a
        keyframe that acts on the scene (a grasp, a place, a press): an arm still above the button it
        was told to press stands where the back-off ends, yet nothing was pressed. With `acted`, one
        of those reached that did not happen sends the plan back to the keyframe before it."""
        for j in range(plan.next_index, len(plan.keyframes)):
            previous = plan.keyframes[j - 1] if j > 0 else None
            if self.reached(obs, plan.keyframes[j]):
                # Reached but it did not happen (a press that did not click): back to the keyframe
                # before it (above the button) and again, the moves the plan is made of.
                plan.next_index = j + 1 if self.done(obs, plan.keyframes[j], previous) else max(j - 1, 0)
                return
            if _acts_on_scene(plan.keyframes[j], previous):
                return

    def replan(self, episode_id: str, keyframes: list[Waypoint]) -> None:
        """Start `episode_id`'s plan over with `keyframes`, planned in the robot's own scene by who
        watches it (the evaluation's instructor, once the item to pick was dropped or knocked away:
        this backend's twin cannot see that). A later goal change still replans in this twin, from
        the keyframes reached, where the item was never dropped."""
        plan = self._plans[episode_id]
        plan.reached_before += plan.keyframes[:plan.next_index]
        plan.keyframes, plan.next_index = list(keyframes), 0

    def _change_goal(self, plan: _Plan, goal: str) -> str:
        twin = self._twin(plan.task)
        variation = variation_for_goal(twin.task, goal)
        if variation is None:
            known = [v.goal for v in twin.task.variations()]
            return f"unknown goal {goal!r}: the scripted expert of {plan.task} knows only {known}"
        # Bring the twin to where the robot is: the same episode, then the keyframes it has reached.
        twin.reset(seed=plan.seed, variation=plan.variation)
        reached = plan.reached_before + plan.keyframes[:plan.next_index]
        for waypoint in reached:
            twin.arm.execute(waypoint)
        twin.set_variation(variation)
        plan.reached_before, plan.keyframes, plan.next_index = reached, list(twin.expert_keyframes()), 0
        plan.goal = goal
        logger.info("goal changed to %r: replanned %d keyframes after %d reached", variation.goal,
                    len(plan.keyframes), len(reached))
        return f"goal changed to {variation.goal!r}, replanned from the current state"

    @staticmethod
    def _describe(obs: Observation, waypoint: Waypoint) -> str:
        from racer_real.language.heuristic import as_waypoint, describe_change, join_clauses

        clauses = describe_change(as_waypoint(obs), waypoint).imperative_clauses()
        return (join_clauses(clauses) or "hold the current pose").capitalize() + "."


def load_scripted_expert(checkpoint_dir: Path, data: dict) -> ScriptedExpertBackend:
    config = load_dataclass(ScriptedExpertConfig, data, where=f"{checkpoint_dir / 'backend.yaml'}")
    scenario = None
    if config.scenario is not None:
        scenario = Path(config.scenario)
        scenario = scenario if scenario.is_absolute() else checkpoint_dir / scenario
    return ScriptedExpertBackend(config, scenario)

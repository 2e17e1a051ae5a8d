"""Roll one perturbation candidate out in the twin and turn a kept rollout into an episode.

A candidate at crucial keyframe i of an expert episode (keyframes: 0 = start, i = the action
of step i-1) runs: reset with the episode's seed and variation -> the recorded expert actions
1..i-1 (checked against the recorded poses) -> the mistake instead of keyframe i -> the
recovery (keyframe i; for grasps first an intermediate waypoint on the approach path) -> the
recorded keyframes i+1.. -> the task's success predicate. After every new motion the scene is
checked for a catastrophe, which ends the rollout.

Nothing renders during a rollout: the plant positions and arm state of every new step are kept
and rendered afterwards for the rollouts that are stored (most candidates are not).
"""

from __future__ import annotations

import dataclasses
import enum
import logging
from typing import TYPE_CHECKING

import numpy as np

from racer_real.augmentation.catastrophic import Catastrophe, SceneMonitor
from racer_real.augmentation.config import AugmentConfig
from racer_real.contracts import ArmState, Observation, Waypoint
from racer_real.dataset.schema import Episode, Step, TransitionType, rotation_angle_deg
from racer_real.errors import DatasetError, SafetyLimitError, SimulationDivergedError, UnreachableError
from racer_real.language.heuristic import as_waypoint, failure_reason
from racer_real.perturbation import Perturbation

if TYPE_CHECKING:
    from racer_real.station.station import DrakeStation

logger = logging.getLogger(__name__)


class Outcome(str, enum.Enum):
    SUCCESS = "success"  # the task succeeded after the recovery: kept
    FAILED = "failed"  # the recovery did not achieve the task: dropped
    CATASTROPHIC = "catastrophic"  # the scene is beyond recovery: stored as such (up to a quota)
    UNREACHABLE = "unreachable"  # the arm refused a motion (no IK, outside the workspace): dropped
    NO_EFFECT = "no_effect"  # the arm ended within 1 cm / 5 deg of the expert anyway (blocked): dropped
    DIVERGED = "diverged"  # the twin's contact solve went non-finite (undone by the station): dropped


@dataclasses.dataclass(frozen=True, kw_only=True)
class Snapshot:
    """What a step's observation needs, without rendering it yet."""

    q_plant: np.ndarray  # every plant position (arm, fingers, objects)
    arm: ArmState


@dataclasses.dataclass(frozen=True, kw_only=True)
class NewStep:
    """A step the rollout adds after the expert prefix: its state, the action taken from it and labels."""

    snapshot: Snapshot
    action: Waypoint | None
    transition_type: TransitionType
    failure_reason: str = ""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Rollout:
    perturbation: Perturbation
    outcome: Outcome
    new_steps: tuple[NewStep, ...]  # from the failure state on; empty unless stored
    catastrophe: Catastrophe | None = None
    detail: str = ""


def snapshot(station: "DrakeStation") -> Snapshot:
    state = station.arm.get_state()
    # Closed on nothing, the fingers' joint positions sum to about -1e-13 m: a width cannot be negative.
    state = dataclasses.replace(state, gripper_width_m=max(0.0, state.gripper_width_m))
    return Snapshot(q_plant=station.plant.GetPositions(station.plant_context).copy(), arm=state)


def render(station: "DrakeStation", snap: Snapshot) -> Observation:
    """Pose the plant as in `snap` and render the camera (the station must be reset afterwards)."""
    station.plant.SetPositions(station.plant_context, snap.q_plant)
    return station.observation_of(station.camera.capture(), snap.arm)


_UNSET = object()
SCENE_MATCH_M = 0.005  # recorded and reproduced object positions agree this closely (they are stored rounded to 1 mm)


def _scene_matches(station: "DrakeStation", episode: Episode) -> bool:
    recorded = {o.name: np.asarray(o.position, dtype=float) for o in episode.info.scene_objects}
    if not recorded:
        return True
    now = {o.name: np.asarray(o.position, dtype=float) for o in station.task.scene_objects(station)}
    return all(name in now and np.linalg.norm(now[name] - p) < SCENE_MATCH_M for name, p in recorded.items())


def reset_variation(station: "DrakeStation", episode: Episode) -> int | None:
    """The `variation` argument that reproduces the recorded scene: None when the recorder let the
    station draw the variation (that draw comes first from the seeded generator and so changes the
    layout), else the index. Checked against the recorded scene objects."""
    info = episode.info
    if info.seed is None:
        raise DatasetError(f"{episode.episode_id} has no seed: a sim episode must record the seed it was reset with")
    for variation in (None, info.variation):
        station.reset(seed=info.seed, variation=variation)
        if station.variation.index == info.variation and _scene_matches(station, episode):
            return variation
    raise DatasetError(f"{episode.episode_id}: resetting task {info.task} with seed {info.seed} does not lay out the "
                       "recorded scene; the task or the scenario changed since it was recorded (re-record it, or pass "
                       "the same --scenario)")


def replay_prefix(station: "DrakeStation", episode: Episode, upto: int, tolerance_m: float,
                  variation=_UNSET) -> None:
    """Reset to the episode's start and execute its recorded actions 1..upto-1, checking each pose."""
    if variation is _UNSET:
        variation = reset_variation(station, episode)
    station.reset(seed=episode.info.seed, variation=variation)
    keyframes = episode.keyframes()
    for j in range(1, upto):
        station.arm.execute(keyframes[j])
        reached = station.arm.get_state().X_BaseEE[:3, 3]
        recorded = episode.steps[j].X_BaseEE[:3, 3]
        if np.linalg.norm(reached - recorded) > tolerance_m:
            raise DatasetError(
                f"{episode.episode_id}: replaying keyframe {j} reached {np.round(reached, 4).tolist()} but the "
                f"recording has {np.round(recorded, 4).tolist()}; the twin or its scenario differs from the one "
                "that recorded the episode (pass the same --scenario / --camera-pose)")


def _too_close(state: ArmState, expert: Waypoint, config: AugmentConfig) -> bool:
    p = config.perturbation
    offset_m = float(np.linalg.norm(state.X_BaseEE[:3, 3] - expert.position))
    reached = as_waypoint(state)
    offset_deg = rotation_angle_deg(reached.quat_xyzw, expert.quat_xyzw)
    return (offset_m < p.min_position_change_m and offset_deg < p.min_rotation_change_deg
            and state.gripper_open == expert.gripper_open)


def roll_out(station: "DrakeStation", episode: Episode, perturbation: Perturbation, config: AugmentConfig,
             variation=_UNSET) -> Rollout:
    """Run one candidate; see the module docstring for the sequence. `variation`: what
    `reset_variation` returned for this episode (found again when not given)."""
    keyframes = episode.keyframes()
    i = perturbation.keyframe_index
    replay_prefix(station, episode, i, config.replay_tolerance_m, variation)
    monitor = SceneMonitor(station, config.catastrophic)
    expert = keyframes[i]
    # (waypoint to execute, label of the step it is taken from); the first is taken from the last prefix step.
    plan: list[tuple[Waypoint, TransitionType]] = [(perturbation.mistake, TransitionType.PERTURBATION)]
    for k, w in enumerate(perturbation.recovery):
        last = k == len(perturbation.recovery) - 1
        plan.append((w, TransitionType.RECOVERY if last else TransitionType.INTERMEDIATE))
    plan += [(w, TransitionType.EXPERT) for w in keyframes[i + 1:]]

    new_steps: list[NewStep] = []
    pending_reason = ""
    for n, (waypoint, _) in enumerate(plan):
        try:
            station.arm.execute(waypoint)
        except (UnreachableError, SafetyLimitError) as e:
            return Rollout(perturbation=perturbation, outcome=Outcome.UNREACHABLE, new_steps=(), detail=str(e))
        except SimulationDivergedError as e:
            return Rollout(perturbation=perturbation, outcome=Outcome.DIVERGED, new_steps=(), detail=str(e))
        state = station.arm.get_state()
        if n == 0:
            if _too_close(state, expert, config):
                return Rollout(perturbation=perturbation, outcome=Outcome.NO_EFFECT, new_steps=())
            pending_reason = failure_reason(as_waypoint(state), expert) or ""
        catastrophe = monitor.check()
        snap = snapshot(station)
        if catastrophe is not None:
            new_steps.append(NewStep(snapshot=snap, action=None, transition_type=TransitionType.CATASTROPHIC,
                                     failure_reason=catastrophe.reason))
            return Rollout(perturbation=perturbation, outcome=Outcome.CATASTROPHIC, new_steps=tuple(new_steps),
                           catastrophe=catastrophe)
        if n + 1 < len(plan):
            action, label = plan[n + 1]
            new_steps.append(NewStep(snapshot=snap, action=action, transition_type=label,
                                     failure_reason=pending_reason if n == 0 else ""))
        else:
            new_steps.append(NewStep(snapshot=snap, action=None, transition_type=TransitionType.EXPERT))
    outcome = Outcome.SUCCESS if station.task_success() else Outcome.FAILED
    return Rollout(perturbation=perturbation, outcome=outcome, new_steps=tuple(new_steps))


def augmented_steps(station: "DrakeStation", episode: Episode, rollout: Rollout) -> list[Step]:
    """The stored episode: the recorded prefix (its images reused), the step that takes the mistake,
    then the rendered new steps. Leaves the station posed arbitrarily: reset it before reuse."""
    p = rollout.perturbation
    i = p.keyframe_index
    prefix = list(episode.steps[:i - 1])
    prefix.append(episode.steps[i - 1].replace(
        action=p.mistake, transition_type=TransitionType.PERTURBATION, failure_reason="",
        meta={**episode.steps[i - 1].meta, "expert_action": _waypoint_json(p.expert), "perturbation": p.kind.value}))
    rendered = []
    for k, new in enumerate(rollout.new_steps):
        meta = {"augmented": True}
        if k == 0:
            meta["failure_state"] = True
        rendered.append(Step.from_observation(render(station, new.snapshot), new.action,
                                              transition_type=new.transition_type,
                                              failure_reason=new.failure_reason, meta=meta))
    return prefix + rendered


def describe(rollout: Rollout) -> dict:
    """The episode meta that records how an augmented episode was made."""
    p = rollout.perturbation
    return {"kind": p.kind.value, "keyframe_index": p.keyframe_index, "mode": p.mode, "two_step": p.two_step,
            "position_offset_m": round(p.position_offset_m, 4), "rotation_offset_deg": round(p.rotation_offset_deg, 2),
            "outcome": rollout.outcome.value,
            "catastrophe": rollout.catastrophe.to_json() if rollout.catastrophe else None}


def _waypoint_json(w: Waypoint) -> dict:
    return {"position": w.position.tolist(), "quat_xyzw": w.quat_xyzw.tolist(), "gripper_open": w.gripper_open,
            "ignore_collision": w.ignore_collision}


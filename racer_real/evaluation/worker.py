"""One evaluation episode in the twin, through the same robot loop and policy server the arm uses.

Runs inside a worker process: stations are built once per (task, domain) and reset per episode.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from pathlib import Path

import numpy as np

from racer_real.evaluation.protocol import EpisodeSpec

logger = logging.getLogger(__name__)


@dataclasses.dataclass
class WorkerState:
    """What a worker process keeps between episodes (one per process, never shared)."""

    stations: dict = dataclasses.field(default_factory=dict)
    clients: dict = dataclasses.field(default_factory=dict)
    instructors: dict = dataclasses.field(default_factory=dict)  # (mode, reach tolerance) -> ExpertInstructor


def _station(state: WorkerState, task: str, domain: str, scenario_path: str | None):
    from racer_real.station import DrakeStation, load_scenario

    key = (task, domain)
    if key not in state.stations:
        state.stations[key] = DrakeStation(load_scenario(scenario_path, domain=domain), task=task, seed=0)
    return state.stations[key]


def _client(state: WorkerState, endpoint: str, timeout_s: float):
    from racer_real.serving import PolicyClient

    if endpoint not in state.clients:
        client = PolicyClient(endpoint, None, timeout_s=timeout_s)
        client.__enter__()
        client.handshake()
        state.clients[endpoint] = client
    return state.clients[endpoint]


def _instructor(state: WorkerState, spec: EpisodeSpec, scenario_path: str | None):
    from racer_real.evaluation.instructor import ExpertInstructor

    if spec.instructions == "supervisor":
        return None
    key = (spec.instructions, tuple(spec.reach_tolerance), spec.wording_seed)
    if key not in state.instructors:
        state.instructors[key] = ExpertInstructor(spec.instructions, scenario_path, seed=spec.wording_seed,
                                                  reach_tolerance=key[1])
    return state.instructors[key]


def run_episode(state: WorkerState, spec: EpisodeSpec, endpoint: str, log_dir: Path, scenario_path: str | None,
                timeout_s: float = 60.0) -> dict:
    """Run one seeded episode of `spec` against the server at `endpoint`; returns its record.

    The record's `catastrophe` is the twin's ground truth on the final scene (`SceneMonitor`: an
    object knocked over, off the table or out of reach, a fixture shoved), or None: it tells whether
    a supervisor that asked for help was right to."""
    from racer_real.augmentation.catastrophic import SceneMonitor
    from racer_real.contracts import SceneBounds
    from racer_real.runtime.console import ScriptedConsole
    from racer_real.runtime.environment import SimEnvironment
    from racer_real.runtime.episode_log import EpisodeLog
    from racer_real.runtime.loop import LoopConfig, RobotLoop
    from racer_real.runtime.safety import SafetyConfig, WaypointValidator

    t0 = time.time()
    station = _station(state, spec.task, spec.domain, scenario_path)
    station.reset(seed=spec.seed)
    monitor = SceneMonitor(station)
    script, new_goal = [], None
    if spec.goal_change:
        change = station.task.goal_change(station.variation, np.random.default_rng(spec.seed))
        new_goal = change.new.goal
        script.append((change.after_keyframe, f"goal {new_goal}"))
    env = SimEnvironment(station, episode_id=spec.key.replace("|", "-"))
    bounds: SceneBounds = station.scenario.bounds
    validator = WaypointValidator(SafetyConfig(workspace=bounds))
    client = _client(state, endpoint, timeout_s)
    instructor = _instructor(state, spec, scenario_path)
    if instructor is not None:
        instructor.start(env, wording_key=spec.scene_key)
    with EpisodeLog(log_dir, spec.task, env.episode_id) as log:
        result = RobotLoop(env, client, validator, ScriptedConsole(script), log,
                           LoopConfig(max_steps=spec.max_steps), instructor=instructor).run()
    catastrophe = monitor.check()
    end_gripper_open = bool(env.arm.get_state().gripper_open)  # a failure's stall: approach (open) or carry/press
    return {**dataclasses.asdict(spec), "key": spec.key, "goal": env.goal, "new_goal": new_goal,
            "success": bool(result.success), "outcome": result.outcome.value, "motions": result.motions,
            "holds": result.holds, "interventions": result.interventions, "message": result.message,
            "reach": instructor.reach_counts() if instructor is not None else None,
            "catastrophe": catastrophe.to_json() if catastrophe is not None else None,
            "end_gripper_open": end_gripper_open, "log_folder": result.log_folder, "wall_s": round(time.time() - t0, 2)}


def close(state: WorkerState) -> None:
    for client in state.clients.values():
        client.__exit__(None, None, None)
    state.clients.clear()
    for instructor in state.instructors.values():
        instructor.close()
    state.instructors.clear()

"""The robot's own waypoint check, and a real server sending a waypoint outside the workspace:
it is refused before the arm moves."""

import numpy as np
import pytest

from racer_real.contracts import SceneBounds
from racer_real.errors import SafetyLimitError
from racer_real.runtime import LoopConfig, Outcome, RobotLoop, SafetyConfig, ScriptedConsole, WaypointValidator
from racer_real.runtime.environment import SimEnvironment
from racer_real.runtime.episode_log import EpisodeLog, read_events
from racer_real.serving import FixedWaypointBackend, FixedWaypointConfig, PolicyClient, PolicyServer, ServerConfig
from runtime_helpers import free_port

DOWN = [1.0, 0.0, 0.0, 0.0]  # gripper pointing down (180 deg about x)
X_EE = np.eye(4)
X_EE[:3, :3] = np.diag([1.0, -1.0, -1.0])
X_EE[:3, 3] = [0.4, 0.0, 0.4]


@pytest.mark.parametrize("raw, match", [
    ([0.5, 0.0, 0.3, *DOWN, 1, 0], None),
    ([np.nan, 0.0, 0.3, *DOWN, 1, 0], "non-finite"),
    ([0.5, 0.0, 0.3, 0.9, 0.0, 0.0, 0.0, 1, 0], "norm 0.9000"),
    ([1.2, 0.0, 0.3, *DOWN, 1, 0], "outside the workspace"),
    ([0.3, 0.4, 0.0, *DOWN, 1, 0], None),
    ([0.8, -0.4, 0.6, *DOWN, 1, 0], "per-step limit is 0.6 m"),
    ([0.5, 0.0, 0.3, 0.0, 0.0, 0.0, 1.0, 1, 0], "turns the gripper 180.0 deg"),
    ([0.5, 0.0, 0.3], "not 9"),
])
def test_validator(raw, match):
    validator = WaypointValidator(SafetyConfig(workspace=SceneBounds()))
    if match is None:
        waypoint = validator.check(np.array(raw), X_EE)
        np.testing.assert_allclose(waypoint.position, raw[:3])
    else:
        with pytest.raises(SafetyLimitError, match=match):
            validator.check(np.array(raw), X_EE)


def test_a_waypoint_outside_the_workspace_is_refused_before_motion(tmp_path):
    from racer_real.station import DrakeStation, load_scenario

    scenario = load_scenario()
    station = DrakeStation(scenario, task="pick_and_place_fruit", seed=0)
    q_before = station.arm_q().copy()
    # A server whose own bounds are wider than the station's: the robot side must not trust them.
    wide = SceneBounds(lower=(-2.0, -2.0, -1.0), upper=(2.0, 2.0, 2.0))
    backend = FixedWaypointBackend(FixedWaypointConfig(waypoint=(1.1, 0.0, 0.3, *DOWN, 1.0, 0.0), scene_bounds=wide))
    endpoint = f"tcp://127.0.0.1:{free_port()}"
    with PolicyServer(backend, ServerConfig(bind=endpoint)), PolicyClient(endpoint, timeout_s=10.0) as client, \
            EpisodeLog(tmp_path, "pick_and_place_fruit", "refuse") as log:
        result = RobotLoop(SimEnvironment(station), client, WaypointValidator(SafetyConfig(workspace=scenario.bounds)),
                           ScriptedConsole(), log, LoopConfig(max_steps=3)).run()
    assert result.outcome is Outcome.REFUSED and "outside the workspace" in result.message
    assert station.arm.motions_executed == 0 and result.motions == 0 and backend.steps_served == 1
    np.testing.assert_allclose(station.arm_q(), q_before, atol=1e-9)
    refused = [e for e in read_events(log.folder) if e["type"] == "refused"]
    assert refused and refused[0]["by"] == "validator"

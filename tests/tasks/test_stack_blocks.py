"""Stack blocks in the twin (an unseen-task test): grasp, align, set down on the named block."""

import numpy as np
import pytest

from racer_real.station import DrakeStation, load_scenario
from racer_real.station.__main__ import run_expert_episode


@pytest.fixture(scope="module")
def station():
    return DrakeStation(load_scenario(), task="stack_blocks", seed=0)


def _variation(station, target):
    return next(v for v in station.task.variations() if v.target == target)


def test_not_solved_at_reset_and_blocks_rest_flat(station):
    station.reset(seed=3)
    assert not station.task_success()
    for color in ("red", "green", "blue", "yellow"):
        X = station.body_pose(f"{color}_block")
        assert X[2, 3] == pytest.approx(0.025, abs=0.0015) and X[2, 2] > 0.999


def test_expert_stacks_the_named_block(station):
    station.reset(seed=1, variation=_variation(station, ("red", "blue")).index)
    episode = run_expert_episode(station, capture=False)
    assert episode["success"], episode
    assert not station.task.success(station, _variation(station, ("red", "green")))
    assert not station.task.success(station, _variation(station, ("blue", "red")))


def test_goal_change_after_the_lift_stacks_on_the_new_block(station):
    station.reset(seed=2, variation=_variation(station, ("green", "yellow")).index)
    change = station.task.goal_change(station.variation, np.random.default_rng(2))
    assert change.new.target[0] == "green" and change.new.target[1] != "yellow"
    for waypoint in station.expert_keyframes()[: change.after_keyframe]:
        station.arm.execute(waypoint)
    assert station.body_pose("green_block")[2, 3] > 0.1
    station.set_variation(change.new)
    for waypoint in station.expert_keyframes():
        station.arm.execute(waypoint)
    assert station.task_success()
    assert not station.task.stacked(station, "green", "yellow")

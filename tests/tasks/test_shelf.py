"""Put item on shelf in the twin: side grasp, insertion onto the named level, success from the plant."""

import numpy as np
import pytest

from racer_real.station import DrakeStation, load_scenario
from racer_real.station.__main__ import run_expert_episode


@pytest.fixture(scope="module")
def station():
    return DrakeStation(load_scenario(), task="put_item_on_shelf", seed=0)


def _variation(station, target):
    return next(v for v in station.task.variations() if v.target == target)


def test_not_solved_at_reset_and_items_stand_on_the_table(station):
    station.reset(seed=3)
    assert not station.task_success()
    for item in ("juice_box", "soup_can"):
        assert station.body_pose(item)[2, 3] == pytest.approx(0.04, abs=0.002)  # upright, not sunk in
        assert station.task.level_of(station, item.replace("_", " ")) is None


def test_expert_puts_the_item_on_the_named_level(station):
    station.reset(seed=1, variation=_variation(station, ("juice box", "top")).index)
    episode = run_expert_episode(station, capture=False)
    assert episode["success"], episode
    assert station.task.level_of(station, "juice box") == "top"
    assert station.task.level_of(station, "soup can") is None  # the other item was left alone
    assert not station.task.success(station, _variation(station, ("juice box", "middle")))

    # Knocked over where it stands, it is still over the top level but no longer a success.
    X = station.body_pose("juice_box")
    lying = X.copy()
    lying[:3, :3] = X[:3, :3] @ np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    lying[2, 3] = X[2, 3] - 0.015  # its 5 cm side down instead of its 8 cm height
    station.set_body_pose("juice_box", lying)
    station.advance(0.3)
    assert station.task.level_of(station, "juice box") == "top" and not station.task.upright(station, "juice box")
    assert not station.task_success()


def test_goal_change_after_the_grasp_goes_to_the_new_level(station):
    station.reset(seed=2, variation=_variation(station, ("soup can", "bottom")).index)
    change = station.task.goal_change(station.variation, np.random.default_rng(1))
    assert change.new.target[0] == "soup can" and change.new.target[1] != "bottom"
    for waypoint in station.expert_keyframes()[: change.after_keyframe]:
        station.arm.execute(waypoint)
    assert station.body_pose("soup_can")[2, 3] > 0.1  # lifted by a real grasp
    station.set_variation(change.new)
    for waypoint in station.expert_keyframes():
        station.arm.execute(waypoint)
    assert station.task_success()
    assert station.task.level_of(station, "soup can") == change.new.target[1]

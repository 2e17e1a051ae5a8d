"""Push buttons in the twin: spring-loaded caps, presses recorded every step, order checked."""

import numpy as np
import pytest

from racer_real.station import DrakeStation, load_scenario
from racer_real.station.__main__ import run_expert_episode
from racer_real.tasks.push_buttons import BUTTONS


@pytest.fixture(scope="module")
def station():
    return DrakeStation(load_scenario(), task="push_buttons", seed=0)


def _variation(station, target):
    return next(v for v in station.task.variations() if v.target == target)


def test_caps_rest_up_on_their_springs(station):
    station.reset(seed=5)
    station.advance(0.5)
    for color in BUTTONS:
        assert -0.001 < station.joint_position(f"{color}_button_joint") <= 1e-4
        assert station.task.cap_top(station, color)[2] == pytest.approx(0.042, abs=0.002)  # housing not sunk in
    assert station.task.presses == ()
    assert not station.task_success()


def test_expert_presses_in_order_and_the_order_matters(station):
    v = _variation(station, ("blue", "red"))
    station.reset(seed=1, variation=v.index)
    assert not station.task_success()
    episode = run_expert_episode(station, capture=False)
    assert episode["success"], episode
    assert station.task.presses == ("blue", "red")
    # The same presses do not solve the reverse order, nor a goal with a third button.
    assert not station.task.success(station, _variation(station, ("red", "blue")))
    assert not station.task.success(station, _variation(station, ("blue", "red", "green")))
    for color in BUTTONS:  # released: the springs pushed the caps back up
        assert station.joint_position(f"{color}_button_joint") > -0.003


def test_goal_change_after_the_first_press_replans_the_rest(station):
    v = _variation(station, ("green", "red", "blue"))
    station.reset(seed=2, variation=v.index)
    change = station.task.goal_change(station.variation, np.random.default_rng(0))
    assert change.new.target == ("green", "blue", "red") and change.after_keyframe == 3
    for waypoint in station.expert_keyframes()[: change.after_keyframe]:
        station.arm.execute(waypoint)
    assert station.task.presses == ("green",)
    station.set_variation(change.new)
    keyframes = station.expert_keyframes()
    assert len(keyframes) == 6  # the two remaining buttons only
    for waypoint in keyframes:
        station.arm.execute(waypoint)
    assert station.task.presses == ("green", "blue", "red")
    assert station.task_success()

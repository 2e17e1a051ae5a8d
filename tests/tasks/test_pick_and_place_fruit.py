import numpy as np
import pytest

from racer_real.station import DrakeStation, load_scenario
from racer_real.station.__main__ import run_expert_episode


@pytest.fixture(scope="module")
def station():
    return DrakeStation(load_scenario(), task="pick_and_place_fruit", seed=0)


def test_not_solved_at_reset_and_expert_solves_it(station):
    station.reset(seed=1)
    assert not station.task_success()
    episode = run_expert_episode(station, capture=False)
    assert episode["success"], episode


def test_grasp_is_a_real_contact_grasp(station):
    """Lift the fruit, shake the arm, and check it is still between the fingers (no welding)."""
    station.reset(seed=2, variation=0)  # the apple
    keyframes = station.expert_keyframes()
    for waypoint in keyframes[:3]:  # approach, grasp, lift
        station.arm.execute(waypoint)
    fruit = station.body_pose("apple")[:3, 3]
    assert fruit[2] > 0.1
    q = station.arm_q()
    station.arm.move_to_joints(q + np.array([0.25, 0, 0, 0, 0, 0, 0]))
    station.arm.move_to_joints(q)
    ee = station.arm.get_state().X_BaseEE[:3, 3]
    assert np.linalg.norm(station.body_pose("apple")[:3, 3] - ee) < 0.02
    assert station.finger_width() > 0.05  # held apart by the apple, not closed on nothing

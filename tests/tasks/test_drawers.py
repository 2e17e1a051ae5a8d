import pytest

from racer_real.station import DrakeStation, load_scenario
from racer_real.station.__main__ import run_expert_episode


@pytest.mark.parametrize("task", ["open_drawer", "close_drawer"])
def test_expert_solves_one_seeded_episode(task):
    station = DrakeStation(load_scenario(), task=task, seed=0)
    station.reset(seed=3)
    assert not station.task_success()
    episode = run_expert_episode(station, capture=False)
    assert episode["success"], episode


def test_goal_change_replans_to_the_new_drawer():
    station = DrakeStation(load_scenario(), task="open_drawer", seed=0)
    station.reset(seed=4, variation=0)
    change = station.task.goal_change(station.variation, station.rng)
    for waypoint in station.expert_keyframes()[: change.after_keyframe]:
        station.arm.execute(waypoint)
    station.set_variation(change.new)
    for waypoint in station.expert_keyframes():
        station.arm.execute(waypoint)
    assert station.task_success()
    assert station.task.opening(station, change.original.target[0]) < 0.05

"""Catastrophes are read from the plant: a fruit off the table, a container knocked over."""

import numpy as np

from racer_real.augmentation.catastrophic import SceneMonitor
from racer_real.tasks.scene import pose_xyz_yaw


def test_monitor_is_quiet_after_a_reset_and_an_expert_motion(fruit_station):
    fruit_station.reset(seed=1)
    monitor = SceneMonitor(fruit_station)
    assert set(monitor.bodies) >= {"apple", "lemon", "banana", "blue_bowl", "green_tray"}
    fruit_station.arm.execute(fruit_station.expert_keyframes()[0])
    assert monitor.check() is None


def test_fruit_falling_off_the_table_is_catastrophic(fruit_station):
    fruit_station.reset(seed=1)
    monitor = SceneMonitor(fruit_station)
    fruit_station.set_body_pose("lemon", pose_xyz_yaw(1.3, 0.0, 0.05, 0.0))  # past the table's far edge
    fruit_station.advance(0.5)  # it falls under gravity
    assert fruit_station.body_pose("lemon")[2, 3] < -0.05
    found = monitor.check()
    assert found is not None and found.kind == "off_table" and found.body == "lemon"
    assert found.reason == "The lemon fell off the table."


def test_tipped_container_is_knocked_over_but_a_rolled_fruit_is_not(fruit_station):
    fruit_station.reset(seed=1)
    monitor = SceneMonitor(fruit_station)
    X = fruit_station.body_pose("apple")
    X[:3, :3] = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])  # a round fruit turned 90 degrees: still fine
    fruit_station.set_body_pose("apple", X)
    assert monitor.check() is None
    X = fruit_station.body_pose("blue_bowl")
    X[:3, :3] = np.array([[1, 0, 0], [0, -1, 0], [0, 0, -1]])  # upside down
    X[2, 3] = 0.05
    fruit_station.set_body_pose("blue_bowl", X)
    found = monitor.check()
    assert found is not None and (found.kind, found.body) == ("knocked_over", "blue_bowl")


def test_a_turned_fixture_is_out_of_place_and_said_to_be_turned(fruit_station):
    from racer_real.augmentation.catastrophic import CatastrophicConfig
    from racer_real.perturbation import rotation_about

    fruit_station.reset(seed=1)
    monitor = SceneMonitor(fruit_station, CatastrophicConfig(fixtures=("blue_bowl",)))  # the bowl as furniture
    X = fruit_station.body_pose("blue_bowl")
    X[:3, :3] = rotation_about(np.array([0.0, 0.0, 1.0]), np.radians(15)) @ X[:3, :3]  # turned in place
    fruit_station.set_body_pose("blue_bowl", X)
    found = monitor.check()
    assert (found.kind, found.body) == ("out_of_place", "blue_bowl")
    assert found.reason == "The blue bowl was turned 15 degrees out of place."
    X[:2, 3] += [0.05, 0.0]  # and shoved
    fruit_station.set_body_pose("blue_bowl", X)
    assert monitor.check().reason == "The blue bowl was shoved 5 cm and turned 15 degrees out of place."


def test_shipped_ask_for_help_config_loads_and_widens_the_papers_mistakes():
    from pathlib import Path

    from racer_real.augmentation.config import AugmentConfig
    from racer_real.config import load_yaml_file

    config = load_yaml_file(AugmentConfig, Path(__file__).resolve().parents[2] / "augmentation/ask_for_help.yaml")
    paper = AugmentConfig().perturbation
    assert config.perturbation.alignment_translation.upper > paper.alignment_translation.upper
    assert config.perturbation.grasp_translation.lower > paper.grasp_translation.upper
    assert config.keep_catastrophic_per_keyframe == 2
    assert paper.push_probability == 0 < config.perturbation.push_probability  # pushes only in this config

import numpy as np
import pytest

from racer_real.errors import ConfigError
from racer_real.station import DEFAULT_SCENARIO, load_scenario


def test_default_scenario_loads_and_camera_faces_the_robot():
    scenario = load_scenario()
    X = scenario.camera.X_BaseCamera()
    assert X[0, 3] > 1.0  # in front of the robot
    optical_axis = X[:3, 2]
    assert optical_axis[0] < -0.8 and optical_axis[2] < 0  # looking back at the robot and down
    assert scenario.plant.discrete_contact_approximation == "sap"


def test_typo_in_scenario_yaml_names_the_key_and_the_fix(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(DEFAULT_SCENARIO.read_text().replace("random_seed:", "random_sed:"))
    with pytest.raises(ConfigError, match=r"unknown key 'random_sed'.*did you mean 'random_seed'"):
        load_scenario(bad)


def test_typo_inside_a_drake_config_is_reported(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(DEFAULT_SCENARIO.read_text().replace("time_step:", "time_stpe:"))
    with pytest.raises(ConfigError, match="time_stpe"):
        load_scenario(bad)


def test_camera_pose_override():
    scenario = load_scenario(camera_pose=(1.0, 0.2, 0.5, -120.0, 0.0, 80.0))
    X = scenario.camera.X_BaseCamera()
    np.testing.assert_allclose(X[:3, 3], [1.0, 0.2, 0.5])
    with pytest.raises(ConfigError, match="6 numbers"):
        load_scenario(camera_pose=(1.0, 0.2))


def test_layout_of_a_seed_does_not_depend_on_naming_the_variation():
    from racer_real.station import DrakeStation

    station = DrakeStation(load_scenario(), task="pick_and_place_fruit", seed=0)
    station.reset(seed=11)
    drawn = station.variation.index
    apple = station.body_pose("apple")
    station.reset(seed=11, variation=drawn)
    np.testing.assert_allclose(station.body_pose("apple"), apple, atol=1e-9)

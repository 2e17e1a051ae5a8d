import numpy as np
from pydrake.all import JointActuatorIndex

from racer_real.station.panda import ARM_JOINTS, PandaDynamics


def test_links_carry_the_real_panda_inertias(empty_station):
    plant, dynamics = empty_station.plant, PandaDynamics.load()
    for name, params in dynamics.links.items():
        M = plant.GetBodyByName(name).default_spatial_inertia()
        assert abs(M.get_mass() - params["mass"]) < 1e-9, name
        np.testing.assert_allclose(M.get_com(), params["com"], atol=1e-9)
        about_com = M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
        ixx, iyy, izz, ixy, ixz, iyz = params["inertia"]
        expected = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        np.testing.assert_allclose(about_com, expected, atol=1e-9, err_msg=name)


def test_actuators_limits_and_coupled_fingers(empty_station):
    plant = empty_station.plant
    names = [plant.get_joint_actuator(JointActuatorIndex(i)).joint().name() for i in range(plant.num_actuators())]
    assert names == list(ARM_JOINTS) + ["panda_finger_joint1"]
    assert plant.num_constraints() >= 1  # the URDF <mimic> became a coupler under SAP
    j4 = plant.GetJointByName("panda_joint4")
    assert abs(j4.position_upper_limits()[0] - (-0.0698)) < 1e-6


def test_pd_holds_the_home_pose(empty_station):
    station = empty_station
    station.reset(seed=0)
    q0 = station.arm_q()
    station.advance(1.0)
    np.testing.assert_allclose(station.arm_q(), q0, atol=1e-3)


def test_building_a_station_logs_no_missing_material_noise(caplog):
    import logging

    from racer_real.station import DrakeStation, load_scenario

    with caplog.at_level(logging.WARNING, logger="drake"):
        DrakeStation(load_scenario(), task="open_drawer", seed=0)
    assert not [r for r in caplog.records if "Material file" in r.getMessage()]
    assert not logging.getLogger("drake").filters  # the filter is gone again: other warnings still show

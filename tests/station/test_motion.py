import numpy as np
import pytest

from racer_real.contracts import Waypoint
from racer_real.errors import SafetyLimitError, UnreachableError
from racer_real.station.motion import time_parameterize
from racer_real.tasks.scene import top_down_grasp


def test_ik_inverts_fk(empty_station):
    kin = empty_station.kinematics
    X = top_down_grasp(np.array([0.5, 0.1, 0.2]), 0.3)
    q = kin.ik(X, kin.dynamics.home_q)
    X_q = kin.fk(q)
    np.testing.assert_allclose(X_q[:3, 3], X[:3, 3], atol=1e-3)
    np.testing.assert_allclose(X_q[:3, :3], X[:3, :3], atol=6e-3)  # IK's 0.005 rad orientation tolerance
    assert np.all(q >= kin.lower - 1e-9) and np.all(q <= kin.upper + 1e-9)


def test_unreachable_waypoint_is_a_typed_error(empty_station):
    kin = empty_station.kinematics
    with pytest.raises(UnreachableError, match="no IK solution"):
        kin.ik(top_down_grasp(np.array([1.6, 0.0, 0.2]), 0.0), kin.dynamics.home_q)


def test_trajectory_respects_joint_limits(empty_station):
    d = empty_station.dynamics
    q0 = d.home_q
    q1 = q0 + np.array([0.6, -0.3, 0.4, 0.5, -0.8, 0.4, 1.0])
    v, a, j = 0.5 * d.velocity, 0.5 * d.acceleration, 0.5 * d.jerk
    traj = time_parameterize([q0, q1], v, a, j)
    ts = np.linspace(0, traj.duration, 400)
    qs = np.array([traj.at(t)[0] for t in ts])
    vs = np.array([traj.at(t)[1] for t in ts])
    np.testing.assert_allclose(qs[0], q0, atol=1e-9)
    np.testing.assert_allclose(qs[-1], q1, atol=1e-9)
    assert np.all(np.abs(vs) <= v * 1.01)
    acc = np.diff(vs, axis=0) / np.diff(ts)[:, None]
    assert np.all(np.abs(acc) <= a * 1.05)


def test_sim_arm_reaches_a_waypoint_and_refuses_out_of_workspace(empty_station):
    station = empty_station
    station.reset(seed=0)
    target = Waypoint.from_pose(top_down_grasp(np.array([0.45, -0.15, 0.25]), 0.2), gripper_open=False,
                                ignore_collision=True)
    result = station.arm.execute(target)
    assert result.status.value == "reached", result
    assert result.position_error_m < 0.005 and result.rotation_error_deg < 1.0
    assert station.arm.get_state().gripper_width_m < 0.005  # closed on nothing
    before = station.arm_q()
    far = Waypoint.from_pose(top_down_grasp(np.array([0.45, 0.9, 0.25]), 0.0), True, True)
    with pytest.raises(SafetyLimitError, match="outside the workspace"):
        station.arm.execute(far)
    np.testing.assert_array_equal(station.arm_q(), before)  # nothing moved

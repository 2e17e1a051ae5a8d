"""FrankyArm against franky-sim (the libfranka protocol over loopback), plus connection errors.

tools/test.sh starts `franky-sim --simulator mujoco --hostname 127.0.0.1` and exports
RACER_FRANKY_SIM=127.0.0.1; for local runs start it yourself and export the variable.
franky-sim serves one client at a time, so every simulator test shares one module-scoped arm.
"""

import os
import socket
import time

import numpy as np
import pytest
from franky_sim import connected_arm

from racer_real.contracts import MotionStatus, SceneBounds, Waypoint
from racer_real.errors import ConfigError, DeviceError, NotConnectedError, SafetyLimitError, UnreachableError
from racer_real.hardware import kinematics as kin
from racer_real.hardware.franky_arm import FrankyArm, FrankyArmConfig
from racer_real.hardware.host_checks import has_realtime_kernel, tcp_probe
from racer_real.hardware.motion_limits import MotionLimits

franky = pytest.importorskip("franky")
SIM = os.environ.get("RACER_FRANKY_SIM")
needs_sim = pytest.mark.skipif(not SIM, reason="RACER_FRANKY_SIM is unset: run tools/test.sh, or start "
                               "`franky-sim --simulator mujoco --hostname 127.0.0.1` and export RACER_FRANKY_SIM=127.0.0.1")


def sim_config(**kw) -> FrankyArmConfig:
    return FrankyArmConfig(robot_ip=SIM or "127.0.0.1", ignore_realtime=True, relative_dynamics_factor=0.3, **kw)


@pytest.fixture(scope="module")
def arm():
    with connected_arm(sim_config()) as a:
        a.move_to_joints(kin.PANDA_Q_HOME)
        a.set_gripper(True)
        yield a


def _home(arm):
    arm.move_to_joints(kin.PANDA_Q_HOME)


# --- without the simulator ------------------------------------------------------------------------

def test_config_is_checked():
    with pytest.raises(ConfigError, match="relative_dynamics_factor"):
        FrankyArmConfig(robot_ip="127.0.0.9", relative_dynamics_factor=0.0)
    with pytest.raises(ConfigError, match="robot_ip"):
        FrankyArmConfig(robot_ip="")


def test_use_before_connect_is_a_typed_error():
    with pytest.raises(NotConnectedError, match="connect"):
        FrankyArm(FrankyArmConfig(robot_ip="127.0.0.1")).get_state()


def test_refused_port_means_fci_off():
    with pytest.raises(DeviceError, match="FCI is off"):
        FrankyArm(FrankyArmConfig(robot_ip="127.0.0.2", ignore_realtime=True)).connect()


def test_probe_of_a_silent_port_times_out_fast():
    # A listener whose accept queue is full drops new SYNs: the silence of an unplugged arm.
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(0)
    port = server.getsockname()[1]
    fillers = []
    try:
        for _ in range(3):
            c = socket.socket()
            c.setblocking(False)
            c.connect_ex(("127.0.0.1", port))
            fillers.append(c)
        time.sleep(0.1)
        t0 = time.monotonic()
        assert tcp_probe("127.0.0.1", port, 0.5) == "unreachable"
        assert time.monotonic() - t0 < 2.0  # libfranka alone waits a minute
        assert tcp_probe("127.0.0.2", port, 0.5) == "refused"
    finally:
        for c in fillers:
            c.close()
        server.close()


# --- against franky-sim ---------------------------------------------------------------------------

@needs_sim
@pytest.mark.franky_sim
def test_realtime_kernel_is_required_unless_ignored():
    if has_realtime_kernel():
        pytest.skip("this machine runs a PREEMPT_RT kernel")
    with pytest.raises(DeviceError, match="PREEMPT_RT.*ignore_realtime"):
        FrankyArm(FrankyArmConfig(robot_ip=SIM)).connect()


@needs_sim
@pytest.mark.franky_sim
def test_fk_matches_frankys_own_model(arm):
    model, F_T_EE, EE_T_K = arm.robot.model, franky.Affine(kin.flange_T_ee()), franky.Affine(np.eye(4))
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(kin.PANDA_Q_LOWER, kin.PANDA_Q_UPPER)
        X = model.pose(franky.Frame.EndEffector, q, F_T_EE, EE_T_K).matrix
        np.testing.assert_allclose(kin.forward_kinematics(q), X, atol=1e-9)


@needs_sim
@pytest.mark.franky_sim
def test_state_comes_from_measured_joints(arm):
    s = arm.get_state()
    np.testing.assert_allclose(s.X_BaseEE, kin.forward_kinematics(s.joint_positions), atol=1e-12)
    np.testing.assert_allclose(s.joint_positions, kin.PANDA_Q_HOME, atol=0.01)
    assert 0.07 < s.gripper_width_m <= 0.081 and s.gripper_open


@needs_sim
@pytest.mark.franky_sim
def test_joint_motion_reaches_target(arm):
    target = kin.PANDA_Q_HOME + np.array([0.3, -0.2, 0.1, 0.3, -0.1, 0.2, -0.3])
    s = arm.move_to_joints(target)
    np.testing.assert_allclose(s.joint_positions, target, atol=0.01)
    _home(arm)


@needs_sim
@pytest.mark.franky_sim
def test_cartesian_waypoints_reach_their_targets(arm):
    X0 = arm.get_state().X_BaseEE
    yaw = np.radians(30)
    Rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    targets = []
    for dp, R in (([0.05, 0.08, -0.12], np.eye(3)), ([-0.05, -0.05, 0.0], Rz), ([0.0, 0.0, 0.0], np.eye(3))):
        X = X0.copy()
        X[:3, 3] += dp
        X[:3, :3] = R @ X0[:3, :3]
        targets.append(X)
    for X in targets:
        r = arm.execute(Waypoint.from_pose(X, gripper_open=True, ignore_collision=True))
        assert r.status is MotionStatus.REACHED, r.message
        assert r.position_error_m < 0.005 and r.rotation_error_deg < 2.0
        # Independently of the adapter: FK of what the simulator measures now.
        X_meas = kin.forward_kinematics(np.array(arm.robot.current_joint_positions))
        assert np.linalg.norm(X_meas[:3, 3] - X[:3, 3]) < 0.005


@needs_sim
@pytest.mark.franky_sim
def test_gripper_closes_with_force_and_opens(arm):
    assert arm.set_gripper(False) < 0.01
    assert not arm.get_state().gripper_open
    X = arm.get_state().X_BaseEE
    r = arm.execute(Waypoint.from_pose(X, gripper_open=True, ignore_collision=True))  # the waypoint opens it
    assert r.final_state.gripper_open and r.final_state.gripper_width_m > 0.07


def _assert_no_motion(arm, q_before):
    assert not arm.robot.is_in_control
    time.sleep(0.1)
    np.testing.assert_allclose(arm.robot.current_joint_positions, q_before, atol=1e-3)


@needs_sim
@pytest.mark.franky_sim
def test_waypoint_outside_workspace_is_refused_before_motion(arm):
    s = arm.get_state()
    below = s.X_BaseEE.copy()
    below[2, 3] = -0.2
    with pytest.raises(SafetyLimitError, match="outside the workspace bounds.*z=-0.200"):
        arm.execute(Waypoint.from_pose(below, gripper_open=True, ignore_collision=True))
    _assert_no_motion(arm, s.joint_positions)


@needs_sim
@pytest.mark.franky_sim
def test_too_large_step_is_refused_before_motion(arm):
    s = arm.get_state()
    far = s.X_BaseEE.copy()
    far[1, 3] += 0.40
    with pytest.raises(SafetyLimitError, match="max_step_translation_m"):
        arm.execute(Waypoint.from_pose(far, gripper_open=True, ignore_collision=True))
    flipped = s.X_BaseEE.copy()
    flipped[:3, :3] = flipped[:3, :3] @ np.diag([-1.0, 1.0, -1.0])  # 180 deg about the EE's y
    with pytest.raises(SafetyLimitError, match="max_step_rotation_deg"):
        arm.execute(Waypoint.from_pose(flipped, gripper_open=True, ignore_collision=True))
    _assert_no_motion(arm, s.joint_positions)


@needs_sim
@pytest.mark.franky_sim
def test_unreachable_waypoint_is_refused_before_motion(arm):
    wide = MotionLimits(bounds=SceneBounds(lower=(-2, -2, -2), upper=(2, 2, 2)),
                        max_step_translation_m=2.0, max_step_rotation_deg=180.0)
    arm.config = sim_config(limits=wide)  # frozen config, swapped whole
    try:
        s = arm.get_state()
        X = s.X_BaseEE.copy()
        X[0, 3] = 1.3
        with pytest.raises(UnreachableError, match="no joint solution"):
            arm.execute(Waypoint.from_pose(X, gripper_open=True, ignore_collision=True))
        _assert_no_motion(arm, s.joint_positions)
    finally:
        arm.config = sim_config()


@needs_sim
@pytest.mark.franky_sim
def test_joint_target_outside_limits_is_refused(arm):
    with pytest.raises(SafetyLimitError, match="joint 4"):
        arm.move_to_joints(np.array([0, 0, 0, 0.5, 0, 1.5, 0.7]))


@needs_sim
@pytest.mark.franky_sim
def test_stop_brings_the_arm_to_rest_and_it_holds(arm):
    target = kin.PANDA_Q_HOME + np.array([0.8, 0, 0, 0, 0, 0, 0])
    arm.robot.move(franky.JointMotion(target), asynchronous=True)
    time.sleep(0.4)
    arm.stop()
    assert not arm.robot.is_in_control
    q_stop = np.array(arm.robot.current_joint_positions)
    time.sleep(0.3)
    np.testing.assert_allclose(arm.robot.current_joint_positions, q_stop, atol=3e-3)
    assert abs(q_stop[0] - target[0]) > 0.1  # it really stopped short
    _home(arm)


@needs_sim
@pytest.mark.franky_sim
def test_free_drive_streams_state_and_then_holds(arm):
    q0 = arm.get_state().joint_positions
    with arm.free_drive(period_s=0.01) as fd:
        states = list(fd.states(duration_s=0.4))
        assert fd.running
    assert not fd.running and not arm.robot.is_in_control
    assert len(states) >= 10
    stamps = [s.timestamp_s for s in states]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    for s in states:  # zero stiffness, gravity compensated: nobody pushes, so it stays put
        np.testing.assert_allclose(s.joint_positions, q0, atol=0.02)
    # Back to position control afterwards.
    s = arm.move_to_joints(kin.PANDA_Q_HOME)
    np.testing.assert_allclose(s.joint_positions, kin.PANDA_Q_HOME, atol=0.01)

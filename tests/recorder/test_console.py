"""The real-arm console: key input, rest proposals, distance display, and (with franky-sim) the
operator driving a simulated Panda through free-drive with a software RealSense."""

import io
import os
import threading
import time

import numpy as np
import pytest

from racer_real.contracts import ArmState, CameraIntrinsics, Waypoint, pose_matrix
from racer_real.recorder.console import ConsoleConfig, ConsoleOperator, RestDetector, TerminalKeys, distance_to
from racer_real.recorder.operator import OperatorQuit, SceneSpec

SIM = os.environ.get("RACER_FRANKY_SIM")


def _state(q, t, gripper_open=True, x=0.4):
    X = np.eye(4)
    X[:3, 3] = (x, 0.0, 0.3)
    return ArmState(joint_positions=np.asarray(q, float), X_BaseEE=X, gripper_width_m=0.08,
                    gripper_open=gripper_open, timestamp_s=t)


def test_rest_is_proposed_once_per_stop_and_only_after_moving():
    detector = RestDetector(ConsoleConfig())
    proposals, t = [], 0.0
    q = np.zeros(7)
    for phase, (speed, x) in enumerate([(0.5, 0.40), (0.0, 0.40), (0.5, 0.45), (0.0, 0.45)]):
        for _ in range(20):
            q = q + speed * 0.02
            t += 0.02
            if detector.update(_state(q, t, x=x)):
                proposals.append(phase)
                detector.keep(_state(q, t, x=x).X_BaseEE)  # as the console does when [k] keeps it
    assert proposals == [1, 3]  # one proposal at each stop, none while moving


def test_keys_come_one_at_a_time_from_a_pipe():
    read_fd, write_fd = os.pipe()
    with os.fdopen(read_fd, "rb", buffering=0) as stream, TerminalKeys(stream) as keys:
        assert keys.poll(0.0) is None
        os.write(write_fd, b"kS")
        assert [keys.poll(1.0), keys.poll(1.0)] == ["k", "s"]
        os.close(write_fd)
        with pytest.raises(OperatorQuit, match="input closed"):
            keys.poll(1.0)


def test_distance_to_a_proposed_pose():
    target = Waypoint(position=[0.5, 0.0, 0.2], quat_xyzw=[1.0, 0.0, 0.0, 0.0], gripper_open=True,
                      ignore_collision=False)
    X = pose_matrix(np.array([0.5, 0.03, 0.24]), np.array([1.0, 0.0, 0.0, 0.0]))
    metres, degrees = distance_to(X, target)
    assert metres == pytest.approx(0.05) and degrees == pytest.approx(0.0, abs=1e-6)


# --- against franky-sim ---------------------------------------------------------------------------

class PipeKeys:
    """Key presses written by the test into a pipe, read by the console's own TerminalKeys."""

    def __init__(self):
        r, self._w = os.pipe()
        self._stream = os.fdopen(r, "rb", buffering=0)
        self.keys = TerminalKeys(self._stream)

    def press(self, keys: str, delay_s: float = 0.0):
        threading.Timer(delay_s, os.write, (self._w, keys.encode())).start()


@pytest.fixture
def devices():
    from racer_real.hardware import kinematics as kin
    from franky_sim import connected_arm

    from racer_real.hardware.franky_arm import FrankyArmConfig
    from racer_real.hardware.realsense_camera import RealSenseCamera
    from racer_real.hardware.recording import SoftwareRGBD

    intr = CameraIntrinsics.from_fov(64, 48, 87.0)
    device = SoftwareRGBD(depth_intrinsics=intr, color_intrinsics=intr)
    stop = threading.Event()

    def feed():  # a camera streaming at 30 Hz
        while not stop.is_set():
            device.inject(np.full((48, 64, 3), 128, np.uint8), np.full((48, 64), 1.0, np.float32))
            time.sleep(1 / 30)

    config = FrankyArmConfig(robot_ip=SIM, ignore_realtime=True, relative_dynamics_factor=0.3)
    with connected_arm(config) as arm, RealSenseCamera.from_software(device) as camera:
        feeder = threading.Thread(target=feed, daemon=True)
        feeder.start()
        arm.move_to_joints(kin.PANDA_Q_HOME)
        arm.set_gripper(True)
        yield arm, camera
        stop.set()
        feeder.join()


@pytest.mark.skipif(not SIM, reason="RACER_FRANKY_SIM is unset: run tools/test.sh, or start franky-sim and export it")
@pytest.mark.franky_sim
def test_console_operator_on_franky_sim(devices):
    arm, camera = devices
    keys = PipeKeys()
    out = io.StringIO()
    operator = ConsoleOperator(arm=arm, camera=camera, X_BaseCamera=np.eye(4), calibration_ref="test.yaml",
                               keys=keys.keys, task="open_drawer", variation=1, out=out)
    keys.press("s")
    info = operator.begin(SceneSpec(task="open_drawer"))
    assert info.domain.value == "real" and info.calibration_ref == "test.yaml" and info.variation == 1
    keys.press("k", 0.3)
    keys.press("c", 0.8)
    keys.press("s", 1.3)
    frames = list(operator.demonstrate())
    assert [f.action.gripper_open for f in frames] == [True, False]  # [k] keeps the pose, [c] closes there
    assert not arm.get_state().gripper_open and frames[1].observation.gripper_open is False
    start = arm.get_state().X_BaseEE
    target = Waypoint.from_pose(start, gripper_open=True, ignore_collision=False)
    target = Waypoint(position=target.position + [0.0, 0.03, 0.0], quat_xyzw=target.quat_xyzw, gripper_open=True,
                      ignore_collision=False)
    keys.press("a", 0.3)  # the arm moves itself to the proposed pose
    reached = operator.guide(target, "perturbation")
    assert distance_to(reached.observation.X_BaseEE, target)[0] < 0.01 and reached.observation.gripper_open
    assert "mm" in out.getvalue() and "to go" in out.getvalue()
    keys.press("y")
    assert operator.succeeded()

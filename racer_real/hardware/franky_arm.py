"""`FrankyArm`: the Franka Panda behind the `Arm` contract, through franky-control (libfranka).

Waypoints run as franky `CartesianMotion`s (ruckig, jerk-limited, straight line in Cartesian
space) scaled by a relative dynamics factor. Every waypoint is checked before anything moves:
workspace box, per-step translation and rotation, and reachability within the joint limits (a
numpy IK from the measured joints). The pose the toolkit reports is forward kinematics of the
*measured* joints for the contract's TCP, never libfranka's `O_T_EE`, which is the desired
pose in franky-sim and depends on Desk's TCP setting on a real arm.

franky-sim (`franky-sim --simulator mujoco --hostname 127.0.0.1`) speaks the same protocol, so
the tests and the bench drive this class against it; never send `set_guiding_mode` to it.
"""

from __future__ import annotations

import dataclasses
import logging
import time

import numpy as np

from racer_real.contracts import Arm, ArmState, MotionResult, MotionStatus, Waypoint, rotation_between_deg
from racer_real.errors import ConfigError, DeviceError, SafetyLimitError, UnreachableError
from racer_real.hardware import kinematics
from racer_real.hardware.freedrive import FreeDrive
from racer_real.hardware.host_checks import FCI_PORT, has_realtime_kernel, tcp_probe
from racer_real.hardware.motion_limits import MotionLimits, check_waypoint

logger = logging.getLogger(__name__)


def _import_franky():
    try:
        import franky
    except ImportError as e:
        raise DeviceError("franky-control is not installed: pip install 'racer_real[real]' "
                          f"(or pip install franky-control) to drive a real Panda ({e})") from None
    return franky


@dataclasses.dataclass(frozen=True, kw_only=True)
class FrankyArmConfig:
    """How `FrankyArm` connects to and drives the Panda."""

    robot_ip: str  # FCI address of the arm (Desk's IP), or 127.0.0.1 for franky-sim
    relative_dynamics_factor: float = 0.1  # fraction of the Panda's velocity/acceleration/jerk limits
    limits: MotionLimits = MotionLimits()  # workspace box and per-step limits, checked before motion
    ignore_realtime: bool = False  # True: run without a PREEMPT_RT kernel (simulators, bench tests)
    connect_timeout_s: float = 3.0  # how long to wait for the arm to answer on its FCI port
    motion_timeout_s: float = 30.0  # a motion still running after this is stopped and reported
    settle_timeout_s: float = 1.5  # after a motion, wait this long at most for the joints to come to rest
    settle_joint_step_rad: float = 2e-4  # "at rest": no joint moved more than this in settle_period_s
    settle_period_s: float = 0.02
    position_tolerance_m: float = 0.01  # REACHED when the measured EE is this close to the waypoint
    rotation_tolerance_deg: float = 3.0
    use_gripper: bool = True  # False for an arm without a Franka Hand
    grasp_force_n: float = 20.0  # force the gripper closes with (the Franka Hand allows up to 70 N continuous)
    gripper_speed_m_s: float = 0.05
    collision_torque_thresholds_nm: tuple[float, ...] = (20.0,) * 7  # reflex thresholds per joint
    collision_force_thresholds_n: tuple[float, ...] = (30.0,) * 6  # reflex thresholds (x y z, rx ry rz)
    recover_errors: bool = True  # call recover_from_errors() at connect and after a reflex
    freedrive_damping: tuple[float, ...] = (0.5,) * 7  # Nms/rad in free-drive: a little drag so the arm does not coast

    def __post_init__(self):
        if not self.robot_ip:
            raise ConfigError("FrankyArmConfig.robot_ip is empty: pass the arm's FCI address (--robot-ip)")
        if not 0.0 < self.relative_dynamics_factor <= 1.0:
            raise ConfigError(f"relative_dynamics_factor must be in (0, 1], got {self.relative_dynamics_factor}")
        if len(self.collision_torque_thresholds_nm) != 7 or len(self.collision_force_thresholds_n) != 6:
            raise ConfigError("collision thresholds need 7 joint torques (Nm) and 6 Cartesian forces (N)")
        if len(self.freedrive_damping) != 7 or min(self.freedrive_damping) < 0:
            raise ConfigError(f"freedrive_damping needs 7 non-negative values, got {self.freedrive_damping}")
        if not 0.0 < self.grasp_force_n <= 140.0:
            raise ConfigError(f"grasp_force_n must be in (0, 140] N (Franka Hand), got {self.grasp_force_n}")
        for name in ("connect_timeout_s", "motion_timeout_s", "settle_timeout_s", "settle_period_s",
                     "position_tolerance_m", "rotation_tolerance_deg", "gripper_speed_m_s"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"FrankyArmConfig.{name} must be positive, got {getattr(self, name)}")


class FrankyArm(Arm):
    """A Franka Panda (+ Franka Hand) driven through franky; use it as a context manager."""

    def __init__(self, config: FrankyArmConfig):
        self.config = config
        self._franky = None
        self._robot = None
        self._gripper = None
        self._gripper_open = True
        self._F_T_EE_robot = kinematics.flange_T_ee()

    # --- connection ---------------------------------------------------------------------------

    @property
    def is_connected(self) -> bool:
        return self._robot is not None

    @property
    def robot(self):
        """The underlying `franky.Robot`, for advanced use (state fields, custom motions)."""
        self._require_connected()
        return self._robot

    def connect(self) -> None:
        if self.is_connected:
            return
        franky = _import_franky()
        ip, cfg = self.config.robot_ip, self.config
        reach = tcp_probe(ip, FCI_PORT, cfg.connect_timeout_s)
        if reach == "unreachable":
            raise DeviceError(f"the arm at {ip} does not answer within {cfg.connect_timeout_s:.1f} s: check the "
                              "Ethernet cable to the control box, that this PC has an address on the robot's "
                              f"subnet, and `ping {ip}`; or run `python -m racer_real.doctor --robot-ip {ip}`")
        if reach == "refused":
            raise DeviceError(f"the arm at {ip} refuses connections on port {FCI_PORT}: FCI is off. Open Desk "
                              f"(https://{ip}/desk), unlock the joints and activate FCI; for franky-sim, start "
                              "`franky-sim --simulator mujoco --hostname 127.0.0.1`")
        if not cfg.ignore_realtime and not has_realtime_kernel():
            raise DeviceError("this kernel has no real-time (PREEMPT_RT) support, which libfranka needs for its "
                              "1 kHz loop: install a PREEMPT_RT kernel (Franka's FCI docs), or set "
                              "ignore_realtime=True (--ignore-realtime) for franky-sim and bench tests")
        realtime = franky.RealtimeConfig.Ignore if cfg.ignore_realtime else franky.RealtimeConfig.Enforce
        try:
            robot = franky.Robot(ip, relative_dynamics_factor=cfg.relative_dynamics_factor,
                                 realtime_config=realtime)
            if robot.has_errors and cfg.recover_errors:
                logger.warning("arm %s reported errors at connect; recovering", ip)
                robot.recover_from_errors()
            robot.set_collision_behavior(list(cfg.collision_torque_thresholds_nm),
                                         list(cfg.collision_force_thresholds_n))
            gripper = franky.Gripper(ip) if cfg.use_gripper else None
        except franky.IncompatibleVersionException as e:
            raise DeviceError(f"the arm at {ip} runs a system version this libfranka does not speak ({e}): install "
                              "the franky-control build that matches the robot's firmware") from None
        except (franky.NetworkException, franky.CommandException, franky.GripperException) as e:
            raise DeviceError(f"connecting to the arm at {ip} failed: {e}. Check that FCI is active in Desk "
                              "and no other program holds the arm") from None
        self._robot, self._gripper = robot, gripper
        self._F_T_EE_robot = np.array(robot.state.F_T_EE.matrix)
        if gripper is not None:
            self._gripper_open = gripper.width > 0.5 * gripper.max_width
        logger.info("connected to the arm at %s (relative dynamics %.2f)", ip, cfg.relative_dynamics_factor)

    def disconnect(self) -> None:
        if self._robot is None:
            return
        try:
            self.stop()
        finally:
            self._robot = self._gripper = None

    # --- state --------------------------------------------------------------------------------

    def get_state(self) -> ArmState:
        self._require_connected()
        q = np.array(self._robot.current_joint_positions, dtype=float)
        width = float(self._gripper.width) if self._gripper is not None else 0.0
        return ArmState(joint_positions=q, X_BaseEE=kinematics.forward_kinematics(q), gripper_width_m=width,
                        gripper_open=self._gripper_open, timestamp_s=time.time())

    # --- motion -------------------------------------------------------------------------------

    def execute(self, waypoint: Waypoint) -> MotionResult:
        self._require_connected()
        franky, cfg = self._franky_module(), self.config
        start = self.get_state()
        check_waypoint(waypoint, start.X_BaseEE, cfg.limits)
        X_target = waypoint.pose()
        if kinematics.inverse_kinematics(X_target, start.joint_positions) is None:
            raise UnreachableError(f"waypoint {np.round(waypoint.position, 3).tolist()} m has no joint solution "
                                   "within the Panda's joint limits near the current posture: refused before "
                                   "moving. Move closer or change the orientation.")
        # The robot's own TCP (Desk) may differ from the contract's: command its flange-equivalent pose.
        X_robot = X_target @ np.linalg.inv(kinematics.flange_T_ee()) @ self._F_T_EE_robot
        motion = franky.CartesianMotion(franky.Affine(X_robot), relative_dynamics_factor=1.0)
        t0 = time.perf_counter()
        message = self._run(motion)
        state = self._settle()
        if not message and self._gripper is not None and waypoint.gripper_open != self._gripper_open:
            self.set_gripper(waypoint.gripper_open)
            state = self.get_state()
        return self._result(waypoint, state, time.perf_counter() - t0, message)

    def move_to_joints(self, q: np.ndarray) -> ArmState:
        self._require_connected()
        q = np.asarray(q, dtype=float).reshape(7)
        outside = (q < kinematics.PANDA_Q_LOWER) | (q > kinematics.PANDA_Q_UPPER)
        if outside.any():
            joints = [f"joint {i + 1}: {q[i]:+.3f} not in [{kinematics.PANDA_Q_LOWER[i]:+.3f}, "
                      f"{kinematics.PANDA_Q_UPPER[i]:+.3f}]" for i in np.flatnonzero(outside)]
            raise SafetyLimitError(f"joint target outside the Panda's joint limits ({'; '.join(joints)}): "
                                   "refused before moving")
        message = self._run(self._franky_module().JointMotion(q))
        if message:
            raise DeviceError(f"joint motion stopped: {message}")
        return self._settle()

    def set_gripper(self, open_: bool) -> float:
        self._require_connected()
        if self._gripper is None:
            raise DeviceError("this FrankyArm runs without a gripper (use_gripper=False)")
        franky, cfg = self._franky_module(), self.config
        try:
            if open_:
                self._gripper.move(self._gripper.max_width, cfg.gripper_speed_m_s)
            else:
                # epsilon_outer = full stroke: any object width (or none) counts as a completed grasp.
                self._gripper.grasp(0.0, cfg.gripper_speed_m_s, cfg.grasp_force_n,
                                    epsilon_inner=0.005, epsilon_outer=self._gripper.max_width)
        except franky.GripperException as e:
            raise DeviceError(f"the gripper failed to {'open' if open_ else 'close'}: {e}. "
                              "Home it in Desk (or gripper.homing()) and retry") from None
        self._gripper_open = bool(open_)
        return float(self._gripper.width)

    def stop(self) -> None:
        """Decelerate the running motion with a stop motion of its own control type; the arm then holds."""
        self._require_connected()
        franky = self._franky_module()
        robot = self._robot
        if not robot.is_in_control:
            return
        kind = robot.current_control_signal_type
        stop_by_kind = {
            franky.ControlSignalType.JointPositions: franky.JointStopMotion,
            franky.ControlSignalType.JointVelocities: franky.JointVelocityStopMotion,
            franky.ControlSignalType.CartesianPose: franky.CartesianStopMotion,
            franky.ControlSignalType.CartesianVelocities: franky.CartesianVelocityStopMotion,
            franky.ControlSignalType.Torques: franky.TorqueStopMotion,
        }
        try:
            robot.move(stop_by_kind[kind](), asynchronous=False)
        except franky.ControlException as e:
            logger.warning("stop motion ended with: %s", e)
            self._recover()
        self._settle()  # the stop motion ends on the desired trajectory; the joints come to rest just after

    def free_drive(self, period_s: float = 0.02) -> FreeDrive:
        """Zero-stiffness joint impedance: a person guides the arm while its state streams.

        `with arm.free_drive() as fd: for state in fd.states(): ...`; leaving the block (or Ctrl-C)
        brings the arm to rest, holding still."""
        self._require_connected()
        return FreeDrive(self._franky_module(), self._robot, self.get_state, period_s=period_s,
                         damping=np.array(self.config.freedrive_damping))

    # --- internals ----------------------------------------------------------------------------

    def _franky_module(self):
        if self._franky is None:
            self._franky = _import_franky()
        return self._franky

    def _run(self, motion) -> str:
        """Run a motion to its end; '' on success, else why it stopped. Ctrl-C stops the arm, then re-raises."""
        franky = self._franky_module()
        try:
            self._robot.move(motion, asynchronous=True)
            if not self._robot.join_motion(timeout=self.config.motion_timeout_s):
                self.stop()
                return f"the motion took longer than motion_timeout_s={self.config.motion_timeout_s} s"
        except KeyboardInterrupt:
            self.stop()
            raise
        except franky.RealtimeException as e:
            raise DeviceError(f"{e}: install a PREEMPT_RT kernel or set ignore_realtime=True") from None
        except franky.ControlException as e:
            logger.warning("motion stopped by the robot: %s", e)
            self._recover()
            return str(e)
        return ""

    def _recover(self) -> None:
        if self.config.recover_errors and self._robot.has_errors:
            self._robot.recover_from_errors()

    def _settle(self) -> ArmState:
        """Wait (bounded) until the measured joints stop moving: the motion ends on the desired trajectory."""
        cfg = self.config
        deadline = time.perf_counter() + cfg.settle_timeout_s
        q_prev = np.array(self._robot.current_joint_positions)
        while time.perf_counter() < deadline:
            time.sleep(cfg.settle_period_s)
            q = np.array(self._robot.current_joint_positions)
            if np.max(np.abs(q - q_prev)) < cfg.settle_joint_step_rad:
                break
            q_prev = q
        return self.get_state()

    def _result(self, waypoint: Waypoint, state: ArmState, duration_s: float, message: str) -> MotionResult:
        X_target = waypoint.pose()
        pos_err = float(np.linalg.norm(state.X_BaseEE[:3, 3] - X_target[:3, 3]))
        rot_err = rotation_between_deg(state.X_BaseEE[:3, :3], X_target[:3, :3])
        reached = (not message and pos_err <= self.config.position_tolerance_m
                   and rot_err <= self.config.rotation_tolerance_deg)
        if not reached and not message:
            message = f"stopped {pos_err * 1000:.1f} mm / {rot_err:.1f} deg from the waypoint"
        return MotionResult(status=MotionStatus.REACHED if reached else MotionStatus.BLOCKED, commanded=waypoint,
                            final_state=state, position_error_m=pos_err, rotation_error_deg=rot_err,
                            duration_s=duration_s, message=message)

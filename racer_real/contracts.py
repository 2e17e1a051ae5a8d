"""The typed data that flows between racer_real's stages, and the device interfaces.

Frame conventions, written down once for the whole toolkit:

- **Base frame (B)**: the Panda's `panda_link0` frame. +X points away from the robot towards
  the front camera, +Y to the robot's left, +Z up. The table top is the plane z = 0.
- **End-effector frame (EE)**: libfranka's default TCP for the Franka Hand: 0.1034 m along the
  flange's +Z, rotated -45 deg about it. Its origin lies between the fingertips, +Z is the
  approach direction (out of the gripper), the fingers close along +/-Y.
- **Camera frame (C)**: OpenCV's: +Z forward along the optical axis, +X right, +Y down in the
  image. Depth images hold metres along +Z, 0 where invalid.
- Poses are 4x4 homogeneous numpy arrays named in Drake's monogram notation: `X_BaseCamera` is
  the camera's pose in the base frame, so p_Base = X_BaseCamera @ p_Camera.
- Quaternions are **(x, y, z, w)**, scalar last, as in RLBench, RVT and scipy. Drake uses
  (w, x, y, z): convert only with `quat_xyzw_to_wxyz` / `quat_wxyz_to_xyzw` below.
"""

from __future__ import annotations

import abc
import dataclasses
import enum
from typing import Protocol, runtime_checkable

import numpy as np

from racer_real.errors import ConfigError, NotConnectedError

WAYPOINT_DIM = 9  # position 3 + quaternion 4 + gripper_open 1 + ignore_collision 1 (the paper's action)


def quat_xyzw_to_wxyz(q_xyzw: np.ndarray) -> np.ndarray:
    q = np.asarray(q_xyzw, dtype=float)
    return np.array([q[3], q[0], q[1], q[2]])


def quat_wxyz_to_xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    q = np.asarray(q_wxyz, dtype=float)
    return np.array([q[1], q[2], q[3], q[0]])


def quat_xyzw_to_matrix(q_xyzw: np.ndarray) -> np.ndarray:
    x, y, z, w = np.asarray(q_xyzw, dtype=float) / np.linalg.norm(q_xyzw)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_quat_xyzw(R: np.ndarray) -> np.ndarray:
    """Rotation matrix -> unit quaternion (x, y, z, w) with w >= 0 (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    if trace > 0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s, (R[1, 0] - R[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def rotation_between_deg(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """The angle of the rotation between two orientation matrices, degrees in [0, 180]."""
    cos = (np.trace(np.asarray(R_a).T @ np.asarray(R_b)) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def pose_matrix(position: np.ndarray, quat_xyzw: np.ndarray) -> np.ndarray:
    X = np.eye(4)
    X[:3, :3] = quat_xyzw_to_matrix(quat_xyzw)
    X[:3, 3] = position
    return X


@dataclasses.dataclass(frozen=True, kw_only=True)
class CameraIntrinsics:
    """Pinhole intrinsics of the image the depth is registered to (OpenCV convention)."""

    width_px: int
    height_px: int
    fx: float  # focal lengths and principal point, pixels
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)  # OpenCV k1 k2 p1 p2 k3
    depth_scale_m: float = 0.001  # metres per raw depth unit (the device's own value for real cameras)

    def __post_init__(self):
        if self.width_px <= 0 or self.height_px <= 0 or self.fx <= 0 or self.fy <= 0:
            raise ConfigError(f"camera intrinsics must be positive, got {self}")

    @property
    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @classmethod
    def from_fov(cls, width_px: int, height_px: int, hfov_deg: float, vfov_deg: float | None = None,
                 **kwargs) -> "CameraIntrinsics":
        fx = 0.5 * width_px / np.tan(np.radians(hfov_deg) / 2)
        fy = fx if vfov_deg is None else 0.5 * height_px / np.tan(np.radians(vfov_deg) / 2)
        return cls(width_px=width_px, height_px=height_px, fx=fx, fy=fy,
                   cx=(width_px - 1) / 2, cy=(height_px - 1) / 2, **kwargs)


@dataclasses.dataclass(frozen=True, kw_only=True)
class CameraFrame:
    """What a `Camera` returns: colour registered to depth, both of the same size."""

    rgb: np.ndarray  # (H, W, 3) uint8
    depth_m: np.ndarray  # (H, W) float32 metres along the optical axis, 0 = invalid
    intrinsics: CameraIntrinsics
    timestamp_s: float
    serial: str

    def __post_init__(self):
        h, w = self.intrinsics.height_px, self.intrinsics.width_px
        if self.rgb.shape != (h, w, 3) or self.rgb.dtype != np.uint8:
            raise ValueError(f"rgb must be ({h}, {w}, 3) uint8, got {self.rgb.shape} {self.rgb.dtype}")
        if self.depth_m.shape != (h, w) or self.depth_m.dtype != np.float32:
            raise ValueError(f"depth must be ({h}, {w}) float32, got {self.depth_m.shape} {self.depth_m.dtype}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class ArmState:
    """Measured state of the arm and gripper."""

    joint_positions: np.ndarray  # (7,) rad
    X_BaseEE: np.ndarray  # (4, 4) end-effector pose from forward kinematics of the measured joints
    gripper_width_m: float  # distance between the fingers
    gripper_open: bool  # the last commanded gripper state (True = open)
    timestamp_s: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class Observation:
    """One synchronised observation of the station: camera frame + arm state + calibration."""

    rgb: np.ndarray  # (H, W, 3) uint8, front camera
    depth_m: np.ndarray  # (H, W) float32 metres, 0 = invalid, registered to rgb
    intrinsics: CameraIntrinsics
    X_BaseCamera: np.ndarray  # (4, 4) camera pose in the robot base frame (from calibration)
    joint_positions: np.ndarray  # (7,) rad
    X_BaseEE: np.ndarray  # (4, 4)
    gripper_width_m: float
    gripper_open: bool
    timestamp_s: float
    camera_serial: str = ""
    calibration_ref: str = ""  # which calibration file produced X_BaseCamera ("sim:ground_truth" in the twin)

    @classmethod
    def from_parts(cls, frame: CameraFrame, arm: ArmState, X_BaseCamera: np.ndarray,
                   calibration_ref: str = "") -> "Observation":
        return cls(rgb=frame.rgb, depth_m=frame.depth_m, intrinsics=frame.intrinsics,
                   X_BaseCamera=np.asarray(X_BaseCamera, dtype=float), joint_positions=arm.joint_positions,
                   X_BaseEE=arm.X_BaseEE, gripper_width_m=arm.gripper_width_m, gripper_open=arm.gripper_open,
                   timestamp_s=frame.timestamp_s, camera_serial=frame.serial, calibration_ref=calibration_ref)

    @property
    def ee_position(self) -> np.ndarray:
        return self.X_BaseEE[:3, 3].copy()

    @property
    def ee_quat_xyzw(self) -> np.ndarray:
        return matrix_to_quat_xyzw(self.X_BaseEE[:3, :3])


@dataclasses.dataclass(frozen=True, kw_only=True)
class Waypoint:
    """The paper's 9-dim action: the next end-effector keyframe pose in the base frame."""

    position: np.ndarray  # (3,) metres, EE origin in the base frame
    quat_xyzw: np.ndarray  # (4,) EE orientation in the base frame, (x, y, z, w)
    gripper_open: bool
    ignore_collision: bool  # True: move directly; False: plan a motion that avoids the scene

    def __post_init__(self):
        position = np.asarray(self.position, dtype=float).reshape(-1)
        quat = np.asarray(self.quat_xyzw, dtype=float).reshape(-1)
        if position.shape != (3,) or quat.shape != (4,):
            raise ValueError(f"waypoint needs position (3,) and quat_xyzw (4,), got {position.shape}, {quat.shape}")
        if not (np.all(np.isfinite(position)) and np.all(np.isfinite(quat))):
            raise ValueError(f"waypoint has non-finite values: {position}, {quat}")
        norm = np.linalg.norm(quat)
        if abs(norm - 1.0) > 1e-3:
            raise ValueError(f"waypoint quaternion must be unit length, got norm {norm:.4f}; normalise it first")
        object.__setattr__(self, "position", position)
        object.__setattr__(self, "quat_xyzw", quat / norm)
        object.__setattr__(self, "gripper_open", bool(self.gripper_open))
        object.__setattr__(self, "ignore_collision", bool(self.ignore_collision))

    def to_array(self) -> np.ndarray:
        return np.concatenate([self.position, self.quat_xyzw,
                               [float(self.gripper_open), float(self.ignore_collision)]])

    @classmethod
    def from_array(cls, a: np.ndarray) -> "Waypoint":
        a = np.asarray(a, dtype=float).reshape(-1)
        if a.shape != (WAYPOINT_DIM,):
            raise ValueError(f"a waypoint array has {WAYPOINT_DIM} values, got {a.shape}")
        quat = a[3:7] / max(np.linalg.norm(a[3:7]), 1e-12)
        return cls(position=a[:3], quat_xyzw=quat, gripper_open=a[7] > 0.5, ignore_collision=a[8] > 0.5)

    @classmethod
    def from_pose(cls, X: np.ndarray, gripper_open: bool, ignore_collision: bool) -> "Waypoint":
        return cls(position=X[:3, 3], quat_xyzw=matrix_to_quat_xyzw(X[:3, :3]),
                   gripper_open=gripper_open, ignore_collision=ignore_collision)

    def pose(self) -> np.ndarray:
        return pose_matrix(self.position, self.quat_xyzw)


class MotionStatus(enum.Enum):
    REACHED = "reached"  # the EE ended within tolerance of the waypoint
    BLOCKED = "blocked"  # the motion ran but contact or a limit stopped it short
    REFUSED = "refused"  # refused before moving (safety limit, unreachable)


@dataclasses.dataclass(frozen=True, kw_only=True)
class MotionResult:
    """What an `Arm` actually did with a waypoint (LeRobot style: report what was sent)."""

    status: MotionStatus
    commanded: Waypoint  # the waypoint as sent after clipping
    final_state: ArmState
    position_error_m: float
    rotation_error_deg: float
    duration_s: float
    message: str = ""


class Device(abc.ABC):
    """A connectable device; use it as a context manager."""

    @abc.abstractmethod
    def connect(self) -> None:
        """Open the connection; raise `DeviceError` with what to check if it fails."""

    @abc.abstractmethod
    def disconnect(self) -> None:
        """Release the device; safe to call twice."""

    @property
    @abc.abstractmethod
    def is_connected(self) -> bool: ...

    def _require_connected(self) -> None:
        if not self.is_connected:
            raise NotConnectedError(f"{type(self).__name__} is not connected: call connect() first "
                                    "or use it as a context manager")

    def __enter__(self):
        self.connect()
        return self

    def __exit__(self, *exc):
        self.disconnect()


class Arm(Device):
    """A 7-DoF arm with a parallel gripper, commanded by keyframe waypoints."""

    @abc.abstractmethod
    def get_state(self) -> ArmState:
        """The measured state now."""

    @abc.abstractmethod
    def execute(self, waypoint: Waypoint) -> MotionResult:
        """Move the EE to `waypoint`, then set the gripper. Checks every limit before moving and
        raises `SafetyLimitError` / `UnreachableError` without motion when one is broken."""

    @abc.abstractmethod
    def move_to_joints(self, q: np.ndarray) -> ArmState:
        """Move to joint positions `q` (rad) with a jerk-limited motion."""

    @abc.abstractmethod
    def set_gripper(self, open_: bool) -> float:
        """Open, or close with the configured grasp force; returns the final width in metres."""

    @abc.abstractmethod
    def stop(self) -> None:
        """Stop any motion and hold the current pose."""


class Camera(Device):
    """A calibrated RGB-D camera whose depth is registered to its colour."""

    @property
    @abc.abstractmethod
    def serial(self) -> str: ...

    @property
    @abc.abstractmethod
    def intrinsics(self) -> CameraIntrinsics: ...

    @abc.abstractmethod
    def capture(self) -> CameraFrame:
        """Wait for the next frame; raise `DeviceError` on timeout."""


@runtime_checkable
class Policy(Protocol):
    """Anything that maps an observation + language to the next waypoint (actor, expert, server client)."""

    def act(self, observation: Observation, goal: str, instruction: str) -> Waypoint: ...


@dataclasses.dataclass(frozen=True, kw_only=True)
class SceneBounds:
    """Axis-aligned workspace box in the base frame: point-cloud crop, actor volume, waypoint check."""

    lower: tuple[float, float, float] = (0.15, -0.45, -0.02)
    upper: tuple[float, float, float] = (0.85, 0.45, 0.68)

    def __post_init__(self):
        if not all(u > l for l, u in zip(self.lower, self.upper)):
            raise ConfigError(f"scene bounds need lower < upper on every axis, got {self.lower} {self.upper}")

    def contains(self, p: np.ndarray, margin_m: float = 0.0) -> bool:
        p = np.asarray(p, dtype=float)
        return bool(np.all(p >= np.array(self.lower) - margin_m) and np.all(p <= np.array(self.upper) + margin_m))

    @property
    def size(self) -> np.ndarray:
        return np.array(self.upper) - np.array(self.lower)

    @property
    def center(self) -> np.ndarray:
        return (np.array(self.upper) + np.array(self.lower)) / 2

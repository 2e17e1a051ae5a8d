"""Typed records of the episode store: `Episode`, `EpisodeInfo`, `Step` and their JSON form.

The on-disk layout and every field are documented in docs/episode_store.md. This module only
knows the types and how they map to JSON; files and folders are store.py's job.

A `Step` is one keyframe: the observation there (the state fields are kept in the record, the
images are loaded only when asked for), the action taken from it (the `Waypoint` to the next
keyframe, `None` on the final step) and the labels of that transition.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
from typing import Any, Callable

import numpy as np

from racer_real.contracts import CameraIntrinsics, Observation, SceneBounds, Waypoint
from racer_real.errors import DatasetError

SCHEMA_VERSION = 1  # bump on any incompatible change of episode.json or the file layout
EPISODE_FORMAT = "racer_real.episode"
DEPTH_UNIT_M = 0.001  # depth PNGs hold uint16 millimetres, 0 = invalid


class TransitionType(str, enum.Enum):
    """What the action taken from a step is (RACER's transition labels)."""

    EXPERT = "expert"  # the demonstrator's action
    PERTURBATION = "perturbation"  # an injected mistake: the action leads into a failure state
    INTERMEDIATE = "intermediate"  # first half of a two-step recovery (back off along the approach path)
    RECOVERY = "recovery"  # the expert action that corrects a failure
    CATASTROPHIC = "catastrophic"  # the scene is beyond recovery from here: a human must reset it


class Domain(str, enum.Enum):
    SIM = "sim"
    REAL = "real"


@dataclasses.dataclass(frozen=True, kw_only=True)
class Instructions:
    """Language labels of one transition; empty until `annotate` fills them."""

    heuristic: str = ""  # template description of the pose / gripper change
    simple: str = ""  # a verb plus an object or a direction
    rich: str = ""  # failure analysis + spatial movement + target attributes + expected outcome
    rich_no_failure_analysis: str = ""  # `rich` without the failure analysis (the paper's ablation)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SceneObject:
    """An object of the scene as the annotator describes it."""

    name: str
    colour: str = ""
    shape: str = ""
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)  # metres, base frame


@dataclasses.dataclass(frozen=True, kw_only=True)
class EpisodeInfo:
    """Everything about an episode that is not per step."""

    task: str
    goal: str  # the task goal in words, e.g. "put the red apple in the bowl"
    variation: int = 0
    domain: Domain = Domain.SIM
    calibration_ref: str = ""  # the calibration file of the camera ("sim:ground_truth" in the twin)
    seed: int | None = None
    parent_id: str | None = None  # the expert episode an augmented episode was derived from
    scene_objects: tuple[SceneObject, ...] = ()
    meta: dict[str, Any] = dataclasses.field(default_factory=dict)  # free-form, JSON-able

    def __post_init__(self):
        object.__setattr__(self, "domain", Domain(self.domain))
        object.__setattr__(self, "scene_objects", tuple(self.scene_objects))
        if not self.task:
            raise DatasetError("an episode needs a task name")


class ImageSource:
    """Where a step's images come from: arrays in memory, or PNG files read on first use."""

    def __init__(self, loader: Callable[[], tuple[np.ndarray, np.ndarray]]):
        self._loader = loader

    @classmethod
    def from_arrays(cls, rgb: np.ndarray, depth_m: np.ndarray) -> "ImageSource":
        return cls(lambda: (rgb, depth_m))

    @functools.cached_property
    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        return self._loader()

    def release(self) -> None:
        """Forget the decoded arrays (read again on next use): a store's worth of decoded steps is
        tens of GB, so bulk readers that keep a smaller product of each step drop them after use."""
        self.__dict__.pop("arrays", None)


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Step:
    """One keyframe of an episode. Build it with `Step.from_observation`."""

    images: ImageSource = dataclasses.field(repr=False)
    intrinsics: CameraIntrinsics
    X_BaseCamera: np.ndarray  # (4, 4)
    joint_positions: np.ndarray  # (7,) rad
    X_BaseEE: np.ndarray  # (4, 4)
    gripper_width_m: float
    gripper_open: bool
    timestamp_s: float
    camera_serial: str = ""
    calibration_ref: str = ""
    action: Waypoint | None = None  # to the next keyframe; None only on the final step
    transition_type: TransitionType = TransitionType.EXPERT
    failure_reason: str = ""  # what went wrong in this step's state ("" when nothing did)
    instructions: Instructions = Instructions()
    meta: dict[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "transition_type", TransitionType(self.transition_type))
        object.__setattr__(self, "X_BaseCamera", np.asarray(self.X_BaseCamera, dtype=float))
        object.__setattr__(self, "X_BaseEE", np.asarray(self.X_BaseEE, dtype=float))
        object.__setattr__(self, "joint_positions", np.asarray(self.joint_positions, dtype=float))

    @classmethod
    def from_observation(cls, observation: Observation, action: Waypoint | None, **labels) -> "Step":
        return cls(images=ImageSource.from_arrays(observation.rgb, observation.depth_m),
                   intrinsics=observation.intrinsics, X_BaseCamera=observation.X_BaseCamera,
                   joint_positions=observation.joint_positions, X_BaseEE=observation.X_BaseEE,
                   gripper_width_m=observation.gripper_width_m, gripper_open=observation.gripper_open,
                   timestamp_s=observation.timestamp_s, camera_serial=observation.camera_serial,
                   calibration_ref=observation.calibration_ref, action=action, **labels)

    @property
    def rgb(self) -> np.ndarray:
        return self.images.arrays[0]

    @property
    def depth_m(self) -> np.ndarray:
        return self.images.arrays[1]

    @property
    def observation(self) -> Observation:
        return Observation(rgb=self.rgb, depth_m=self.depth_m, intrinsics=self.intrinsics,
                           X_BaseCamera=self.X_BaseCamera, joint_positions=self.joint_positions,
                           X_BaseEE=self.X_BaseEE, gripper_width_m=self.gripper_width_m,
                           gripper_open=self.gripper_open, timestamp_s=self.timestamp_s,
                           camera_serial=self.camera_serial, calibration_ref=self.calibration_ref)

    def replace(self, **changes) -> "Step":
        return dataclasses.replace(self, **changes)

    def point_cloud(self, bounds: SceneBounds | None = None):
        """The depth back-projected into the base frame as an Open3D cloud with colours,
        cropped to `bounds` when given. Invalid depth (0) is dropped."""
        import open3d as o3d

        points, colours = backproject(self.depth_m, self.rgb, self.intrinsics, self.X_BaseCamera, bounds)
        cloud = o3d.geometry.PointCloud()
        cloud.points = o3d.utility.Vector3dVector(points)
        cloud.colors = o3d.utility.Vector3dVector(colours)
        return cloud


def backproject(depth_m: np.ndarray, rgb: np.ndarray, intrinsics: CameraIntrinsics, X_BaseCamera: np.ndarray,
                bounds: SceneBounds | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole back-projection (the images are registered and undistorted) -> base-frame points
    (N, 3) float64 and colours (N, 3) in [0, 1]."""
    v, u = np.nonzero(np.isfinite(depth_m) & (depth_m > 0))
    z = depth_m[v, u].astype(float)
    p_C = np.stack([(u - intrinsics.cx) * z / intrinsics.fx, (v - intrinsics.cy) * z / intrinsics.fy, z], axis=1)
    p_B = p_C @ X_BaseCamera[:3, :3].T + X_BaseCamera[:3, 3]  # (N, 3)
    colours = rgb[v, u].astype(float) / 255.0
    if bounds is not None:
        keep = np.all((p_B >= np.array(bounds.lower)) & (p_B <= np.array(bounds.upper)), axis=1)
        p_B, colours = p_B[keep], colours[keep]
    return p_B, colours


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class Episode:
    info: EpisodeInfo
    steps: tuple[Step, ...]
    episode_id: str | None = None  # set when read from a store, e.g. "episode_000012"

    def __post_init__(self):
        object.__setattr__(self, "steps", tuple(self.steps))

    @property
    def task(self) -> str:
        return self.info.task

    @property
    def goal(self) -> str:
        return self.info.goal

    def keyframes(self) -> list[Waypoint]:
        """Start pose followed by every action (the layout the crucial-keyframe rules expect)."""
        s0 = self.steps[0]
        start = Waypoint.from_pose(s0.X_BaseEE, gripper_open=s0.gripper_open, ignore_collision=False)
        return [start] + [s.action for s in self.steps if s.action is not None]


# ---- JSON form ---------------------------------------------------------------------------

def _finite(values, name: str) -> list:
    a = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(a)):
        raise DatasetError(f"{name} has non-finite values {a.tolist()}; an episode stores finite numbers only")
    return a.tolist()  # float repr round-trips exactly through JSON


def waypoint_to_json(w: Waypoint | None) -> dict | None:
    if w is None:
        return None
    return {"position": _finite(w.position, "action.position"), "quat_xyzw": _finite(w.quat_xyzw, "action.quat"),
            "gripper_open": w.gripper_open, "ignore_collision": w.ignore_collision}


def waypoint_from_json(d: dict | None) -> Waypoint | None:
    if d is None:
        return None
    return Waypoint(position=np.array(d["position"], dtype=float), quat_xyzw=np.array(d["quat_xyzw"], dtype=float),
                    gripper_open=_bool(d["gripper_open"], "gripper_open"),
                    ignore_collision=_bool(d["ignore_collision"], "ignore_collision"))


def _bool(value, name: str) -> bool:
    if not isinstance(value, bool):
        raise DatasetError(f"{name} must be true or false, got {value!r}")
    return value


def info_to_json(info: EpisodeInfo) -> dict:
    return {"task": info.task, "goal": info.goal, "variation": int(info.variation), "domain": info.domain.value,
            "calibration_ref": info.calibration_ref, "seed": info.seed, "parent_id": info.parent_id,
            "scene_objects": [{"name": o.name, "colour": o.colour, "shape": o.shape,
                               "position": _finite(o.position, f"scene object {o.name} position")}
                              for o in info.scene_objects],
            "meta": info.meta}


def info_from_json(d: dict) -> EpisodeInfo:
    objects = tuple(SceneObject(name=o["name"], colour=o.get("colour", ""), shape=o.get("shape", ""),
                                position=tuple(float(x) for x in o["position"]))
                    for o in d.get("scene_objects", []))
    return EpisodeInfo(task=d["task"], goal=d["goal"], variation=int(d.get("variation", 0)),
                       domain=Domain(d["domain"]), calibration_ref=d.get("calibration_ref", ""),
                       seed=d.get("seed"), parent_id=d.get("parent_id"), scene_objects=objects,
                       meta=dict(d.get("meta", {})))


def intrinsics_to_json(k: CameraIntrinsics) -> dict:
    return {"width_px": k.width_px, "height_px": k.height_px, "fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy,
            "distortion": list(k.distortion), "depth_scale_m": k.depth_scale_m}


def intrinsics_from_json(d: dict) -> CameraIntrinsics:
    return CameraIntrinsics(width_px=int(d["width_px"]), height_px=int(d["height_px"]), fx=float(d["fx"]),
                            fy=float(d["fy"]), cx=float(d["cx"]), cy=float(d["cy"]),
                            distortion=tuple(float(x) for x in d.get("distortion", (0.0,) * 5)),
                            depth_scale_m=float(d.get("depth_scale_m", DEPTH_UNIT_M)))


def step_to_json(step: Step, rgb_file: str, depth_file: str) -> dict:
    return {
        "rgb": rgb_file, "depth": depth_file, "depth_unit_m": DEPTH_UNIT_M,
        "intrinsics": intrinsics_to_json(step.intrinsics),
        "X_BaseCamera": _finite(step.X_BaseCamera, "X_BaseCamera"),
        "joint_positions": _finite(step.joint_positions, "joint_positions"),
        "X_BaseEE": _finite(step.X_BaseEE, "X_BaseEE"),
        "gripper_width_m": _finite(step.gripper_width_m, "gripper_width_m"),
        "gripper_open": bool(step.gripper_open), "timestamp_s": _finite(step.timestamp_s, "timestamp_s"),
        "camera_serial": step.camera_serial, "calibration_ref": step.calibration_ref,
        "action": waypoint_to_json(step.action), "transition_type": step.transition_type.value,
        "failure_reason": step.failure_reason, "instructions": dataclasses.asdict(step.instructions),
        "meta": step.meta,
    }


def step_from_json(d: dict, images: ImageSource) -> Step:
    return Step(images=images, intrinsics=intrinsics_from_json(d["intrinsics"]),
                X_BaseCamera=np.array(d["X_BaseCamera"], dtype=float),
                joint_positions=np.array(d["joint_positions"], dtype=float),
                X_BaseEE=np.array(d["X_BaseEE"], dtype=float), gripper_width_m=float(d["gripper_width_m"]),
                gripper_open=_bool(d["gripper_open"], "gripper_open"), timestamp_s=float(d["timestamp_s"]),
                camera_serial=d.get("camera_serial", ""), calibration_ref=d.get("calibration_ref", ""),
                action=waypoint_from_json(d["action"]), transition_type=TransitionType(d["transition_type"]),
                failure_reason=d.get("failure_reason", ""), instructions=Instructions(**d.get("instructions", {})),
                meta=dict(d.get("meta", {})))


def check_schema_version(version, where: str) -> None:
    """Refuse what this code cannot read, saying what to do about it."""
    if not isinstance(version, int) or isinstance(version, bool):
        raise DatasetError(f"{where}: schema_version must be an integer, got {version!r}")
    if version > SCHEMA_VERSION:
        raise DatasetError(f"{where} was written with episode-store schema version {version}, but this "
                           f"racer_real reads versions up to {SCHEMA_VERSION}: upgrade racer_real to read it")
    if version < 1:
        raise DatasetError(f"{where}: schema_version {version} is not a valid version (versions start at 1)")


def check_pose(X, name: str) -> list[str]:
    """Problems with a 4x4 rigid transform (empty when fine)."""
    X = np.asarray(X, dtype=float)
    if X.shape != (4, 4):
        return [f"{name} must be 4x4, got shape {X.shape}"]
    if not np.all(np.isfinite(X)):
        return [f"{name} has non-finite values"]
    problems = []
    if np.abs(X[:3, :3].T @ X[:3, :3] - np.eye(3)).max() > 1e-4 or abs(np.linalg.det(X[:3, :3]) - 1) > 1e-4:
        problems.append(f"{name} rotation is not orthonormal with determinant 1")
    if np.abs(X[3] - [0, 0, 0, 1]).max() > 1e-9:
        problems.append(f"{name} last row must be [0, 0, 0, 1]")
    return problems


def rotation_angle_deg(q1_xyzw: np.ndarray, q2_xyzw: np.ndarray) -> float:
    """Angle of the relative rotation between two unit quaternions, degrees."""
    d = abs(float(np.dot(q1_xyzw, q2_xyzw)))
    return math.degrees(2.0 * math.acos(min(1.0, d)))


def grasp_angle_deg(q1_xyzw: np.ndarray, q2_xyzw: np.ndarray) -> float:
    """`rotation_angle_deg` up to the parallel gripper's half turn about its approach axis (+Z_EE):
    two grasps that differ only by it are the same grasp. The half turn q * (0, 0, 1, 0) is (y, -x, w, -z)."""
    x, y, z, w = np.asarray(q2_xyzw, dtype=float)
    return min(rotation_angle_deg(q1_xyzw, q2_xyzw), rotation_angle_deg(q1_xyzw, np.array([y, -x, w, -z])))

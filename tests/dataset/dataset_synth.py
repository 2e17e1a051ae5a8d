"""Synthetic observations and episodes for the dataset tests (random images, plausible poses)."""

from __future__ import annotations

import numpy as np

from racer_real.contracts import CameraIntrinsics, Observation, Waypoint, pose_matrix
from racer_real.dataset import EpisodeInfo, SceneObject, Step, TransitionType

INTRINSICS = CameraIntrinsics.from_fov(96, 64, 87.0, 58.0)


def random_pose(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return pose_matrix(rng.uniform([0.3, -0.3, 0.05], [0.7, 0.3, 0.5]), q / np.linalg.norm(q))


def observation(rng: np.random.Generator, t: float = 0.0) -> Observation:
    h, w = INTRINSICS.height_px, INTRINSICS.width_px
    depth = rng.uniform(0.3, 2.5, (h, w)).astype(np.float32)
    depth[rng.random((h, w)) < 0.1] = 0.0  # invalid pixels
    return Observation(rgb=rng.integers(0, 256, (h, w, 3), dtype=np.uint8), depth_m=depth, intrinsics=INTRINSICS,
                       X_BaseCamera=random_pose(rng), joint_positions=rng.uniform(-2, 2, 7),
                       X_BaseEE=random_pose(rng), gripper_width_m=float(rng.uniform(0, 0.08)),
                       gripper_open=bool(rng.random() < 0.5), timestamp_s=t, camera_serial="sim",
                       calibration_ref="sim:ground_truth")


def waypoint(rng: np.random.Generator) -> Waypoint:
    return Waypoint.from_pose(random_pose(rng), gripper_open=bool(rng.random() < 0.5), ignore_collision=False)


def steps(rng: np.random.Generator, n: int) -> list[Step]:
    kinds = list(TransitionType)
    return [Step.from_observation(observation(rng, 0.5 * i), waypoint(rng) if i < n - 1 else None,
                                  transition_type=kinds[i % len(kinds)], failure_reason="missed" if i == 1 else "",
                                  meta={"dense_index": 10 * i})
            for i in range(n)]


def info(task: str = "pick_and_place_fruit", **changes) -> EpisodeInfo:
    fields = dict(task=task, goal="put the red apple in the bowl", variation=2, domain="sim",
                  calibration_ref="sim:ground_truth", seed=7,
                  scene_objects=(SceneObject(name="apple", colour="red", shape="sphere", position=(0.5, 0.1, 0.04)),),
                  meta={"operator": "test"})
    fields.update(changes)
    return EpisodeInfo(**fields)

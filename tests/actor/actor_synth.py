"""A synthetic table-top task for the actor tests: touch the red or the blue cube, as the language says.

Clouds are built directly (table grid + two cubes); `synthetic_observation` renders the same kind of
scene as an RGB-D image from a camera looking straight down, for the Observation path.
"""

from __future__ import annotations

import numpy as np

from racer_real.actor.data import ActorSample
from racer_real.actor.language import format_language
from racer_real.contracts import CameraIntrinsics, Observation, Waypoint, pose_matrix

DOWN_QUAT = np.array([1.0, 0.0, 0.0, 0.0])  # EE +Z pointing down (x, y, z, w)
CUBE_M = 0.06
COLORS = {"red": (0.9, 0.1, 0.1), "blue": (0.1, 0.2, 0.9)}


def home_pose() -> np.ndarray:
    return pose_matrix(np.array([0.45, 0.0, 0.4]), DOWN_QUAT)


def _cube_points(center_xy, step=0.01) -> np.ndarray:
    g = np.arange(0, CUBE_M + 1e-9, step) - CUBE_M / 2
    xs, ys, zs = np.meshgrid(g, g, g + CUBE_M / 2, indexing="ij")
    p = np.stack([xs, ys, zs], -1).reshape(-1, 3)
    on_surface = (np.abs(p[:, :2]).max(1) >= CUBE_M / 2 - 1e-9) | (p[:, 2] >= CUBE_M - 1e-9)
    return p[on_surface] + np.array([center_xy[0], center_xy[1], 0.0])


def _table_points(step=0.03) -> np.ndarray:
    xs, ys = np.meshgrid(np.arange(0.16, 0.85, step), np.arange(-0.44, 0.45, step), indexing="ij")
    return np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], -1)


def random_layout(rng: np.random.Generator):
    while True:
        red, blue = rng.uniform([0.3, -0.3], [0.75, 0.3], size=(2, 2))
        if np.linalg.norm(red - blue) > 0.15:
            return red, blue


def scene_sample(rng: np.random.Generator) -> ActorSample:
    red, blue = random_layout(rng)
    color = rng.choice(["red", "blue"])
    table = _table_points()
    cubes = {"red": _cube_points(red), "blue": _cube_points(blue)}
    points = np.concatenate([table, cubes["red"], cubes["blue"]]).astype(np.float32)
    colors = np.concatenate([np.full_like(table, 0.5), np.tile(COLORS["red"], (len(cubes["red"]), 1)),
                             np.tile(COLORS["blue"], (len(cubes["blue"]), 1))]).astype(np.float32)
    xy = red if color == "red" else blue
    target = Waypoint(position=[xy[0], xy[1], CUBE_M], quat_xyzw=DOWN_QUAT, gripper_open=color == "red",
                      ignore_collision=False)
    return ActorSample(points=points, colors=colors, gripper_open=True, gripper_width_m=0.08, X_BaseEE=home_pose(),
                       language=format_language(f"touch the {color} cube", f"move above the {color} cube"),
                       target=target)


def scene_samples(n: int, seed: int = 0) -> list[ActorSample]:
    rng = np.random.default_rng(seed)
    return [scene_sample(rng) for _ in range(n)]


def synthetic_observation(red_xy, blue_xy, size=(160, 120)) -> Observation:
    """Top-down RGB-D view (camera 1 m above the table) of the two-cube scene."""
    w, h = size
    K = CameraIntrinsics.from_fov(w, h, 70.0)
    X_BaseCamera = np.eye(4)
    X_BaseCamera[:3, :3] = np.array([[0, -1, 0], [-1, 0, 0], [0, 0, -1]], dtype=float)  # columns: x_C, y_C, z_C
    X_BaseCamera[:3, 3] = [0.5, 0.0, 1.0]
    v, u = np.mgrid[0:h, 0:w]
    # The camera looks down, so a pixel's ray meets the table at (x, y) = camera + depth * ray.
    rx, ry = (u - K.cx) / K.fx, (v - K.cy) / K.fy
    depth = np.ones((h, w), np.float32)
    rgb = np.full((h, w, 3), 128, np.uint8)
    for xy, name in ((red_xy, "red"), (blue_xy, "blue")):
        d_top = 1.0 - CUBE_M
        tx, ty = 0.5 - ry * d_top, -rx * d_top  # where the ray meets the cube's top face
        top = (np.abs(tx - xy[0]) <= CUBE_M / 2) & (np.abs(ty - xy[1]) <= CUBE_M / 2)
        depth[top] = d_top
        rgb[top] = (np.array(COLORS[name]) * 255).astype(np.uint8)
    return Observation(rgb=rgb, depth_m=depth, intrinsics=K, X_BaseCamera=X_BaseCamera,
                       joint_positions=np.zeros(7), X_BaseEE=home_pose(), gripper_width_m=0.08,
                       gripper_open=True, timestamp_s=0.0)

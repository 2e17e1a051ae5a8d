"""One point-cloud pipeline for the twin and the real D455: Observation -> base-frame cloud.

depth (metres, the camera's own intrinsics) -> camera-frame points with colour -> base frame
through `X_BaseCamera` (the calibration) -> crop to the scene bounds -> voxel downsample ->
statistical outlier removal -> optionally the table plane (z = 0) removed by RANSAC.

Back-projection is numpy on (H, W) planes, gathering only the pixels inside the bounds:
bench/perception.py checks it gives the same points as Open3D's `create_from_rgbd_image` + crop
and measures it faster (24 vs 40 ms per 848x480 frame on the 2-core dev machine). Outliers are
removed after the voxel grid because the neighbour search then runs on ~4x fewer points (3x
faster end to end); a flying pixel still lands in a voxel of its own, far from its neighbours.
"""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np
import open3d as o3d

from racer_real.contracts import CameraIntrinsics, Observation, SceneBounds
from racer_real.errors import ConfigError

logger = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True, kw_only=True)
class CloudConfig:
    """Tuning of the filtering steps (the defaults suit a D455 at 0.5-1.5 m)."""

    outlier_neighbors: int = 16  # statistical outlier removal: neighbours per point
    outlier_std_ratio: float = 2.0  # drop points whose mean neighbour distance is beyond mean + k*std
    table_search_height_m: float = 0.03  # RANSAC looks for the table among points with |z| below this
    table_distance_m: float = 0.006  # points this close to the fitted plane are table (~3x D455 RMS at 1 m)
    table_max_tilt_deg: float = 10.0  # a fitted plane tilted more than this is not the table
    table_min_points: int = 200  # fewer candidates than this: no table in view, nothing removed
    ransac_iterations: int = 200
    ransac_seed: int = 0  # Open3D's RANSAC is random; seeded so a cloud is reproducible

    def __post_init__(self):
        if self.outlier_neighbors < 1 or self.outlier_std_ratio <= 0:
            raise ConfigError("CloudConfig.outlier_neighbors must be >= 1 and outlier_std_ratio > 0, got "
                              f"{self.outlier_neighbors} and {self.outlier_std_ratio}")
        if self.table_search_height_m <= 0 or self.table_distance_m <= 0:
            raise ConfigError("CloudConfig.table_search_height_m and table_distance_m must be positive, got "
                              f"{self.table_search_height_m} and {self.table_distance_m}")
        if not 0 <= self.table_max_tilt_deg < 90:
            raise ConfigError(f"CloudConfig.table_max_tilt_deg must lie in [0, 90), got {self.table_max_tilt_deg}")
        if self.table_min_points < 3 or self.ransac_iterations < 1:
            raise ConfigError("CloudConfig.table_min_points must be >= 3 and ransac_iterations >= 1, got "
                              f"{self.table_min_points} and {self.ransac_iterations}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class PointCloud:
    """Points in the robot base frame with their colours."""

    points: np.ndarray  # (N, 3) float32 metres, base frame
    colors: np.ndarray  # (N, 3) float32 in [0, 1], RGB

    def __post_init__(self):
        if self.points.ndim != 2 or self.points.shape[1] != 3 or self.colors.shape != self.points.shape:
            raise ValueError(f"a point cloud needs points and colors of shape (N, 3), got "
                             f"{self.points.shape} and {self.colors.shape}")
        object.__setattr__(self, "points", np.ascontiguousarray(self.points, dtype=np.float32))
        object.__setattr__(self, "colors", np.ascontiguousarray(self.colors, dtype=np.float32))

    def __len__(self) -> int:
        return len(self.points)

    def centroid(self) -> np.ndarray:
        """Mean point (3,) in metres; raises ValueError on an empty cloud."""
        if len(self) == 0:
            raise ValueError("the point cloud is empty: widen the crop bounds or check the camera's view")
        return self.points.mean(axis=0, dtype=np.float64)

    def crop(self, bounds: SceneBounds) -> "PointCloud":
        keep = _inside(self.points, bounds)
        return PointCloud(points=self.points[keep], colors=self.colors[keep])

    def to_open3d(self) -> o3d.geometry.PointCloud:
        pcd = o3d.geometry.PointCloud()
        pcd.points = o3d.utility.Vector3dVector(self.points.astype(np.float64))
        pcd.colors = o3d.utility.Vector3dVector(self.colors.astype(np.float64))
        return pcd

    @classmethod
    def from_open3d(cls, pcd: o3d.geometry.PointCloud) -> "PointCloud":
        points = np.asarray(pcd.points, dtype=np.float32).reshape(-1, 3)
        colors = np.asarray(pcd.colors, dtype=np.float32).reshape(-1, 3) if pcd.has_colors() \
            else np.zeros_like(points)
        return cls(points=points, colors=colors)


def pixel_rays(intrinsics: CameraIntrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Normalised image coordinates (x/z, y/z) of the pixel centres, distortion undone, as float32
    arrays that broadcast to (H, W): (1, W) and (H, 1) for an undistorted image, else (H, W) each."""
    h, w = intrinsics.height_px, intrinsics.width_px
    if not any(intrinsics.distortion):
        x = (np.arange(w, dtype=np.float64) - intrinsics.cx) / intrinsics.fx
        y = (np.arange(h, dtype=np.float64) - intrinsics.cy) / intrinsics.fy
        return x.astype(np.float32)[None, :], y.astype(np.float32)[:, None]
    import cv2  # only distorted (colour-registered) images need it

    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))  # (H, W) each
    pixels = np.stack([u, v], axis=-1).reshape(-1, 1, 2)  # (H*W, 1, 2)
    undistorted = cv2.undistortPoints(pixels, intrinsics.matrix, np.asarray(intrinsics.distortion, dtype=float))
    undistorted = undistorted.reshape(h, w, 2).astype(np.float32)  # (H, W, 2)
    return undistorted[..., 0], undistorted[..., 1]


def backproject(depth_m: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
    """Depth (H, W) metres -> (H, W, 3) float32 points in the camera frame; (0, 0, 0) where invalid."""
    depth = _checked_depth(depth_m, intrinsics)
    x, y = pixel_rays(intrinsics)
    return np.stack([x * depth, y * depth, depth], axis=-1)  # (H, W, 3)


def observation_to_cloud(observation: Observation, bounds: SceneBounds, *, voxel_m: float = 0.005,
                         remove_outliers: bool = True, remove_table_plane: bool = False,
                         config: CloudConfig = CloudConfig()) -> PointCloud:
    """The observation's depth and colour as a base-frame cloud cropped to `bounds`.

    `voxel_m` 0 keeps every point. With `remove_table_plane`, RANSAC fits the plane near z = 0 (so a
    slightly wrong calibration still finds it) and drops the points on it.
    """
    if voxel_m < 0 or not math.isfinite(voxel_m):
        raise ConfigError(f"voxel_m must be >= 0 metres (0 = no downsampling), got {voxel_m}")
    depth = _checked_depth(observation.depth_m, observation.intrinsics)
    if observation.rgb.shape != depth.shape + (3,):
        raise ValueError(f"rgb {observation.rgb.shape} is not registered to depth {depth.shape}: "
                         "align colour to depth before building a cloud")
    points, keep = _base_frame_planes(depth, observation.intrinsics, observation.X_BaseCamera, bounds)
    # One gather of the kept pixels from (H, W) planes: cheaper than building (N, 3) for every pixel.
    kept = np.flatnonzero(keep)  # (N,)
    cloud = PointCloud(points=np.stack([plane.ravel()[kept] for plane in points], axis=1),
                       colors=observation.rgb.reshape(-1, 3)[kept] * np.float32(1 / 255))
    return filter_cloud(cloud, voxel_m=voxel_m, remove_outliers=remove_outliers,
                        remove_table_plane=remove_table_plane, config=config)


def filter_cloud(cloud: PointCloud, *, voxel_m: float, remove_outliers: bool, remove_table_plane: bool,
                 config: CloudConfig = CloudConfig()) -> PointCloud:
    """Voxel downsampling, outlier removal and table removal on a base-frame cloud."""
    if len(cloud) == 0:
        return cloud
    pcd = cloud.to_open3d()
    if voxel_m > 0:
        pcd = pcd.voxel_down_sample(voxel_m)
    if remove_outliers and len(pcd.points) > config.outlier_neighbors:
        pcd, _ = pcd.remove_statistical_outlier(config.outlier_neighbors, config.outlier_std_ratio)
    if remove_table_plane:
        pcd = _remove_table(pcd, config)
    return PointCloud.from_open3d(pcd)


def _remove_table(pcd: o3d.geometry.PointCloud, config: CloudConfig) -> o3d.geometry.PointCloud:
    points = np.asarray(pcd.points)  # (N, 3)
    near = np.flatnonzero(np.abs(points[:, 2]) < config.table_search_height_m)
    if len(near) < config.table_min_points:
        logger.debug("no table in view: %d points near z = 0, need %d", len(near), config.table_min_points)
        return pcd
    o3d.utility.random.seed(config.ransac_seed)
    plane, _ = pcd.select_by_index(near).segment_plane(config.table_distance_m, 3, config.ransac_iterations)
    normal = np.asarray(plane[:3]) / np.linalg.norm(plane[:3])
    tilt_deg = math.degrees(math.acos(min(1.0, abs(normal[2]))))
    if tilt_deg > config.table_max_tilt_deg:
        logger.warning("table plane not removed: the best plane near z = 0 is tilted %.1f deg (limit %.1f); "
                       "check the calibration", tilt_deg, config.table_max_tilt_deg)
        return pcd
    distance = np.abs(points @ np.asarray(plane[:3]) + plane[3]) / np.linalg.norm(plane[:3])  # (N,)
    table = near[distance[near] < config.table_distance_m]
    return pcd.select_by_index(table, invert=True)


def _base_frame_planes(depth: np.ndarray, intrinsics: CameraIntrinsics, X_BaseCamera: np.ndarray,
                       bounds: SceneBounds) -> tuple[list[np.ndarray], np.ndarray]:
    """Base-frame x, y, z of every pixel as three (H, W) float32 planes, and the mask of valid pixels
    inside `bounds`. p_Base = R (z * ray) + t = z * (R ray) + t, with R ray per pixel."""
    X = np.asarray(X_BaseCamera, dtype=np.float32)
    x, y = pixel_rays(intrinsics)
    keep = depth > 0  # (H, W)
    planes = []
    for axis in range(3):
        direction = X[axis, 0] * x + X[axis, 1] * y + X[axis, 2]  # (H, W) or (1, W) + (H, 1)
        plane = depth * direction + X[axis, 3]  # (H, W)
        keep &= (plane >= bounds.lower[axis]) & (plane <= bounds.upper[axis])
        planes.append(plane)
    return planes, keep


def _inside(points: np.ndarray, bounds: SceneBounds) -> np.ndarray:
    lower, upper = np.asarray(bounds.lower), np.asarray(bounds.upper)
    return np.all((points >= lower) & (points <= upper), axis=1)


def _checked_depth(depth_m: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
    depth = np.asarray(depth_m)
    if depth.shape != (intrinsics.height_px, intrinsics.width_px):
        raise ValueError(f"depth is {depth.shape} but the intrinsics are for "
                         f"({intrinsics.height_px}, {intrinsics.width_px})")
    # The contract says 0 = invalid; a stray inf/NaN from a renderer must not become a point.
    return np.where(np.isfinite(depth) & (depth > 0), depth, 0).astype(np.float32)

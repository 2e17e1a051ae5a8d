"""Time per 848x480 D455 observation -> base-frame cloud: numpy vs Open3D back-projection.

    python bench/perception.py [--repeats 30]

The scene is a table with a box, ray cast analytically and passed through the D455 noise model,
seen from the front camera pose (~1 m away). Both back-projections are checked to give the same
points before anything is timed. Also times the filter order (voxel grid before or after the
statistical outlier removal), since that choice dominates the pipeline's cost.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree

from racer_real.contracts import Observation, SceneBounds
from racer_real.perception import CloudConfig, PointCloud, filter_cloud, observation_to_cloud, pixel_rays
from racer_real.station.d455 import D455Config


EVERYTHING = SceneBounds(lower=(-1e3, -1e3, -1e3), upper=(1e3, 1e3, 1e3))


def scene_observation(seed: int) -> Observation:
    intr = D455Config().intrinsics()
    eye, target = np.array([1.25, 0.05, 0.55]), np.array([0.45, 0.0, 0.0])
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    X = np.eye(4)
    X[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    X[:3, 3] = eye
    x, y = np.broadcast_arrays(*pixel_rays(intr))
    rays = np.stack([x, y, np.ones_like(x)], axis=-1).astype(np.float64)  # (H, W, 3)
    d = rays @ X[:3, :3].T  # (H, W, 3) base-frame directions, z_camera = 1
    box_lo, box_hi = np.array([0.45, -0.08, 0.0]), np.array([0.55, 0.08, 0.12])
    with np.errstate(divide="ignore", invalid="ignore"):
        t_table = np.where(d[..., 2] < 0, -eye[2] / d[..., 2], np.inf)
        t1, t2 = (box_lo - eye) / d, (box_hi - eye) / d
        t_near, t_far = np.minimum(t1, t2).max(axis=-1), np.maximum(t1, t2).min(axis=-1)
        t_box = np.where((t_near <= t_far) & (t_near > 0), t_near, np.inf)
    depth = D455Config().apply_depth_noise(np.minimum(t_table, t_box).astype(np.float32),
                                           np.random.default_rng(seed))
    rgb = np.where((t_box < t_table)[..., None], np.uint8([200, 30, 30]), np.uint8([90, 90, 90])).astype(np.uint8)
    return Observation(rgb=rgb, depth_m=depth, intrinsics=intr, X_BaseCamera=X, joint_positions=np.zeros(7),
                       X_BaseEE=np.eye(4), gripper_width_m=0.08, gripper_open=True, timestamp_s=0.0)


def numpy_backprojection(obs: Observation, bounds: SceneBounds) -> PointCloud:
    """observation_to_cloud's own back-projection, transform and crop, without the filters."""
    return observation_to_cloud(obs, bounds, voxel_m=0.0, remove_outliers=False)


def open3d_backprojection(obs: Observation, bounds: SceneBounds) -> PointCloud:
    i = obs.intrinsics
    rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
        o3d.geometry.Image(np.ascontiguousarray(obs.rgb)), o3d.geometry.Image(obs.depth_m),
        depth_scale=1.0, depth_trunc=1e6, convert_rgb_to_intensity=False)
    pcd = o3d.geometry.PointCloud.create_from_rgbd_image(
        rgbd, o3d.camera.PinholeCameraIntrinsic(i.width_px, i.height_px, i.fx, i.fy, i.cx, i.cy),
        extrinsic=np.linalg.inv(obs.X_BaseCamera))  # Open3D's extrinsic is X_CameraBase
    box = o3d.geometry.AxisAlignedBoundingBox(np.array(bounds.lower), np.array(bounds.upper))
    return PointCloud.from_open3d(pcd.crop(box))


def open3d_tensor_backprojection(obs: Observation, bounds: SceneBounds) -> PointCloud:
    t = o3d.t.geometry
    rgbd = t.RGBDImage(t.Image(np.ascontiguousarray(obs.rgb)), t.Image(obs.depth_m))
    pcd = t.PointCloud.create_from_rgbd_image(
        rgbd, o3d.core.Tensor(obs.intrinsics.matrix), o3d.core.Tensor(np.linalg.inv(obs.X_BaseCamera)),
        depth_scale=1.0, depth_max=1e6)
    cloud = PointCloud(points=pcd.point.positions.numpy(), colors=pcd.point.colors.numpy())  # colours 0..1
    return cloud.crop(bounds)


def outliers_then_voxel(cloud: PointCloud, voxel_m: float, config: CloudConfig) -> PointCloud:
    pcd, _ = cloud.to_open3d().remove_statistical_outlier(config.outlier_neighbors, config.outlier_std_ratio)
    return PointCloud.from_open3d(pcd.voxel_down_sample(voxel_m))


def check_same_points(reference: PointCloud, other: PointCloud, name: str) -> None:
    # The tensor API emits points in another order: match each to its nearest numpy point.
    gap, nearest = cKDTree(reference.points).query(other.points)
    if not (len(other) == len(reference) and gap.max() < 1e-5
            and np.abs(other.colors - reference.colors[nearest]).max() < 1e-6):
        raise RuntimeError(f"{name} back-projection differs from numpy's: fix it before timing it")


def timed_interleaved(fns: dict, repeats: int) -> dict[str, np.ndarray]:
    """Milliseconds per call; the candidates take turns so load from other processes hits all alike."""
    for fn in fns.values():
        fn()  # warm-up
    times = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            start = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - start)
    return {name: np.array(t) * 1e3 for name, t in times.items()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--voxel-m", type=float, default=0.005)
    args = parser.parse_args(argv)
    obs = scene_observation(args.seed)
    bounds = SceneBounds()
    config = CloudConfig()
    reference = numpy_backprojection(obs, bounds)
    check_same_points(reference, open3d_backprojection(obs, bounds), "Open3D legacy")
    check_same_points(reference, open3d_tensor_backprojection(obs, bounds), "Open3D tensor")

    def full(backprojection, **kwargs):
        return lambda: filter_cloud(backprojection(obs, bounds), voxel_m=args.voxel_m, remove_outliers=True,
                                    remove_table_plane=False, **kwargs)

    groups = {
        "back-projection + transform + crop": {
            "numpy (used)": lambda: numpy_backprojection(obs, bounds),
            "Open3D legacy": lambda: open3d_backprojection(obs, bounds),
            "Open3D tensor": lambda: open3d_tensor_backprojection(obs, bounds),
        },
        "observation -> cloud (voxel + outliers)": {
            "observation_to_cloud (numpy)": lambda: observation_to_cloud(obs, bounds, voxel_m=args.voxel_m),
            "Open3D legacy back-projection": full(open3d_backprojection),
            "observation_to_cloud + table removal":
                lambda: observation_to_cloud(obs, bounds, voxel_m=args.voxel_m, remove_table_plane=True),
        },
        "filter order on the cropped cloud": {
            "voxel then outliers (used)": lambda: filter_cloud(reference, voxel_m=args.voxel_m,
                                                               remove_outliers=True, remove_table_plane=False),
            "outliers then voxel": lambda: outliers_then_voxel(reference, args.voxel_m, config),
        },
    }
    print(f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}; open3d {o3d.__version__}, "
          f"numpy {np.__version__}")
    print(f"848x480 D455 observation: {np.count_nonzero(obs.depth_m)} valid pixels, {len(reference)} inside "
          f"the bounds, {len(observation_to_cloud(obs, bounds, voxel_m=args.voxel_m))} points after the "
          f"{args.voxel_m * 1e3:.0f} mm voxel grid and outlier removal; {args.repeats} interleaved repeats")
    print(f"{'':<44} {'median ms':>10} {'p90 ms':>8}")
    for title, fns in groups.items():
        print(title)
        for name, ms in timed_interleaved(fns, args.repeats).items():
            print(f"  {name:<42} {np.median(ms):>10.2f} {np.percentile(ms, 90):>8.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The perception pipeline on analytically ray-cast scenes seen by a pinhole camera at a known pose."""

import dataclasses

import numpy as np
import open3d as o3d
import pytest

from racer_real.contracts import CameraIntrinsics, Observation, SceneBounds
from racer_real.errors import ConfigError
from racer_real.perception import PointCloud, backproject, observation_to_cloud
from racer_real.station.d455 import D455Config

BOX_LOWER = np.array([0.45, -0.08, 0.0])  # a 10 x 16 x 12 cm box standing on the table
BOX_UPPER = np.array([0.55, 0.08, 0.12])
BOX_RGB = (200, 30, 30)
TABLE_RGB = (90, 90, 90)


def look_at(eye, target) -> np.ndarray:
    """X_BaseCamera of an OpenCV camera (+Z forward, +Y down) at `eye` looking at `target`."""
    z = np.asarray(target, float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    X = np.eye(4)
    X[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    X[:3, 3] = eye
    return X


def render(intrinsics: CameraIntrinsics, X_BaseCamera: np.ndarray, box: bool = True):
    """Ideal depth (+inf where nothing) and colour of the table plane z = 0 and a box, by ray casting."""
    u, v = np.meshgrid(np.arange(intrinsics.width_px), np.arange(intrinsics.height_px))
    rays_camera = np.stack([(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy,
                            np.ones(u.shape)], axis=-1)  # (H, W, 3) with z = 1, so t is depth
    d = rays_camera @ X_BaseCamera[:3, :3].T  # (H, W, 3) base-frame directions
    o = X_BaseCamera[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_table = np.where(d[..., 2] < 0, -o[2] / d[..., 2], np.inf)
        t_box = np.full(u.shape, np.inf)
        if box:  # slab test
            t1, t2 = (BOX_LOWER - o) / d, (BOX_UPPER - o) / d
            t_near = np.minimum(t1, t2).max(axis=-1)
            t_far = np.maximum(t1, t2).min(axis=-1)
            t_box = np.where((t_near <= t_far) & (t_near > 0), t_near, np.inf)
    depth = np.minimum(t_table, t_box).astype(np.float32)
    rgb = np.empty(u.shape + (3,), np.uint8)
    rgb[:] = TABLE_RGB
    rgb[t_box < t_table] = BOX_RGB
    return depth, rgb


def observation(depth, rgb, intrinsics, X_BaseCamera) -> Observation:
    return Observation(rgb=rgb, depth_m=depth, intrinsics=intrinsics, X_BaseCamera=X_BaseCamera,
                       joint_positions=np.zeros(7), X_BaseEE=np.eye(4), gripper_width_m=0.08,
                       gripper_open=True, timestamp_s=0.0)


@pytest.fixture(scope="module")
def camera():
    intrinsics = D455Config().intrinsics()
    return intrinsics, look_at(np.array([1.25, 0.05, 0.55]), [0.45, 0.0, 0.0])


@pytest.fixture(scope="module")
def scene(camera):
    intrinsics, X = camera
    depth, rgb = render(intrinsics, X)
    ideal = D455Config(noise=False).apply_depth_noise(depth, np.random.default_rng(0))
    return observation(ideal, rgb, intrinsics, X)


WIDE = SceneBounds(lower=(0.0, -1.0, -0.05), upper=(1.2, 1.0, 0.5))


def distance_to_scene(points: np.ndarray) -> np.ndarray:
    """Distance of each point to the nearest surface: table top or the box's boundary."""
    table = np.abs(points[:, 2])
    outside = np.maximum(np.maximum(BOX_LOWER - points, points - BOX_UPPER), 0)
    inside = np.minimum(points - BOX_LOWER, BOX_UPPER - points).min(axis=1)
    box = np.where((outside > 0).any(axis=1), np.linalg.norm(outside, axis=1), np.maximum(inside, 0))
    return np.minimum(table, box)


def test_points_land_on_the_true_surfaces_in_the_base_frame(scene):
    cloud = observation_to_cloud(scene, WIDE, voxel_m=0.0, remove_outliers=False)
    assert isinstance(cloud, PointCloud) and cloud.points.dtype == np.float32
    assert len(cloud) > 200_000  # most of the 407k pixels; the far table lies outside WIDE
    assert distance_to_scene(cloud.points).max() < 0.001
    red = np.all(np.isclose(cloud.colors, np.array(BOX_RGB) / 255), axis=1)
    top = cloud.points[red & (cloud.points[:, 2] > BOX_UPPER[2] - 0.001)]
    assert len(top) > 500
    np.testing.assert_allclose(top[:, 2], BOX_UPPER[2], atol=0.001)
    assert np.all(top[:, :2] >= BOX_LOWER[:2] - 0.001) and np.all(top[:, :2] <= BOX_UPPER[:2] + 0.001)
    # the box faces the camera on +X: its front face is seen, its back face is not
    side = cloud.points[red & (cloud.points[:, 2] < BOX_UPPER[2] - 0.002)]
    assert np.any(np.abs(side[:, 0] - BOX_UPPER[0]) < 0.001)
    assert not np.any(np.abs(side[:, 0] - BOX_LOWER[0]) < 0.001)


def test_backproject_matches_open3d(scene):
    points = backproject(scene.depth_m, scene.intrinsics)  # (H, W, 3) camera frame
    valid = scene.depth_m > 0
    np.testing.assert_array_equal(points[~valid], 0)
    i = scene.intrinsics
    pcd = o3d.geometry.PointCloud.create_from_depth_image(
        o3d.geometry.Image(scene.depth_m), o3d.camera.PinholeCameraIntrinsic(i.width_px, i.height_px, i.fx, i.fy,
                                                                              i.cx, i.cy),
        depth_scale=1.0, depth_trunc=1e6)
    np.testing.assert_allclose(points[valid], np.asarray(pcd.points), atol=1e-5)  # both row-major
    # the pipeline's own base-frame path against Open3D's RGB-D cloud with the same extrinsic
    everything = SceneBounds(lower=(-1e3, -1e3, -1e3), upper=(1e3, 1e3, 1e3))
    cloud = observation_to_cloud(scene, everything, voxel_m=0.0, remove_outliers=False)
    rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
        o3d.geometry.Image(scene.rgb), o3d.geometry.Image(scene.depth_m), depth_scale=1.0, depth_trunc=1e6,
        convert_rgb_to_intensity=False)
    pcd = o3d.geometry.PointCloud.create_from_rgbd_image(
        rgbd, o3d.camera.PinholeCameraIntrinsic(i.width_px, i.height_px, i.fx, i.fy, i.cx, i.cy),
        extrinsic=np.linalg.inv(scene.X_BaseCamera))
    np.testing.assert_allclose(cloud.points, np.asarray(pcd.points), atol=1e-5)
    np.testing.assert_allclose(cloud.colors, np.asarray(pcd.colors), atol=1e-6)


def test_crop_and_voxel_size_are_respected(scene):
    bounds = SceneBounds(lower=(0.3, -0.2, -0.01), upper=(0.7, 0.2, 0.2))
    voxel = 0.01
    cloud = observation_to_cloud(scene, bounds, voxel_m=voxel, remove_outliers=False)
    assert np.all(cloud.points >= np.array(bounds.lower) - 1e-6)
    assert np.all(cloud.points <= np.array(bounds.upper) + 1e-6)
    full = observation_to_cloud(scene, bounds, voxel_m=0.0, remove_outliers=False)
    # Open3D anchors its grid half a voxel below the cloud's min corner: one point per occupied cell.
    origin = full.points.min(axis=0) - voxel / 2
    cells = np.unique(np.floor((full.points - origin) / voxel).astype(np.int64), axis=0)
    assert len(cloud) == pytest.approx(len(cells), rel=0.01)
    assert len(cloud) < len(full) / 5
    gaps = np.asarray(cloud.to_open3d().compute_nearest_neighbor_distance())
    assert np.median(gaps) == pytest.approx(voxel, rel=0.3)


def test_table_plane_removal_leaves_the_box(scene):
    kept = observation_to_cloud(scene, WIDE, voxel_m=0.005, remove_table_plane=True)
    with_table = observation_to_cloud(scene, WIDE, voxel_m=0.005)
    assert np.count_nonzero(np.abs(with_table.points[:, 2]) < 0.003) > 1000
    assert np.count_nonzero(kept.points[:, 2] < 0.005) < 0.01 * len(kept)
    red = np.all(np.abs(kept.colors - np.array(BOX_RGB) / 255) < 0.02, axis=1)
    assert red.mean() > 0.95 and red.sum() > 300
    top = kept.points[kept.points[:, 2] > BOX_UPPER[2] - 0.0005]  # voxels on the top face only
    assert top.mean(axis=0)[:2] == pytest.approx((BOX_LOWER[:2] + BOX_UPPER[:2]) / 2, abs=0.003)


def test_noisy_d455_depth_still_finds_the_box_top(camera):
    intrinsics, X = camera
    depth, rgb = render(intrinsics, X)
    noisy = D455Config().apply_depth_noise(depth, np.random.default_rng(0))
    cloud = observation_to_cloud(observation(noisy, rgb, intrinsics, X), WIDE, remove_table_plane=True)
    top = cloud.points[np.abs(cloud.points[:, 2] - BOX_UPPER[2]) < 0.01]
    assert len(top) > 100
    assert top[:, 2].mean() == pytest.approx(BOX_UPPER[2], abs=0.002)
    assert np.percentile(distance_to_scene(cloud.points), 95) < 0.006


def test_empty_view_and_bad_input(camera, scene):
    intrinsics, X = camera
    empty = observation(np.zeros((intrinsics.height_px, intrinsics.width_px), np.float32), scene.rgb, intrinsics, X)
    cloud = observation_to_cloud(empty, WIDE, remove_table_plane=True)
    assert len(cloud) == 0 and cloud.points.shape == (0, 3)
    with pytest.raises(ValueError, match="empty"):
        cloud.centroid()
    with pytest.raises(ConfigError, match="voxel_m"):
        observation_to_cloud(scene, WIDE, voxel_m=-0.01)
    with pytest.raises(ValueError, match="registered"):
        observation_to_cloud(dataclasses.replace(scene, rgb=scene.rgb[:, :-1]), WIDE)


def test_distorted_intrinsics_undo_the_distortion():
    import cv2

    intr = dataclasses.replace(D455Config().intrinsics(), distortion=(0.05, -0.02, 0.001, 0.0005, 0.0))
    point = np.array([[0.12, -0.07, 0.9]])
    pixel, _ = cv2.projectPoints(point, np.zeros(3), np.zeros(3), intr.matrix, np.array(intr.distortion))
    u, v = np.round(pixel.reshape(2)).astype(int)
    depth = np.zeros((intr.height_px, intr.width_px), np.float32)
    depth[v, u] = 0.9
    # re-project the pixel centre through the distortion and compare with the back-projected point
    back = backproject(depth, intr)[v, u]
    again, _ = cv2.projectPoints(back[None].astype(float), np.zeros(3), np.zeros(3), intr.matrix,
                                 np.array(intr.distortion))
    np.testing.assert_allclose(again.reshape(2), (u, v), atol=1e-3)

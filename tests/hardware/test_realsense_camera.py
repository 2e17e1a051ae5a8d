"""RealSenseCamera through librealsense itself: a software device (syncer, align, pointcloud),
`.db3` recordings played by `rs.pipeline`, and recordings loaded as devices of an `rs.context`."""

import time

import numpy as np
import pytest

from racer_real.contracts import CameraIntrinsics
from racer_real.errors import ConfigError, DeviceError
from racer_real.hardware.realsense_camera import RealSenseCamera, RealSenseConfig
from racer_real.hardware.realsense_sources import RecordingEndedError
from racer_real.hardware.recording import SoftwareRGBD, write_recording

rs = pytest.importorskip("pyrealsense2")

W, H = 848, 480
COLOR = CameraIntrinsics(width_px=W, height_px=H, fx=431.0, fy=430.5, cx=421.3, cy=242.1)
DEPTH = CameraIntrinsics(width_px=W, height_px=H, fx=425.2, fy=425.2, cx=426.0, cy=238.4)
SCALE = 1e-4  # not the 1 mm default, so a hard-coded scale would show
X_ColorDepth = np.eye(4)
X_ColorDepth[0, 3] = 0.059  # the depth (left IR) imager sits 59 mm beside the colour one


def scene(k=0):
    """A wall at 1.2 m with a box at 0.7 m, and a colour pattern that changes with k."""
    depth = np.full((H, W), 1.2, np.float32)
    depth[150:330, 300:520] = 0.7
    depth[:, :20] = 0.0  # the D455's invalid left band
    rng = np.random.default_rng(k)
    rgb = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    return rgb, depth


def registered(**kw):
    return SoftwareRGBD(depth_intrinsics=COLOR, color_intrinsics=COLOR, depth_scale_m=SCALE, **kw)


def test_registered_frames_come_through_exactly():
    rgb, depth = scene()
    with RealSenseCamera.from_software(registered()) as cam:
        cam._source.device.inject(rgb, depth)
        f = cam.capture()
    assert f.intrinsics.depth_scale_m == pytest.approx(SCALE, rel=1e-6)  # from the sensor's depth_units
    assert (f.intrinsics.fx, f.intrinsics.cy) == pytest.approx((COLOR.fx, COLOR.cy))
    np.testing.assert_array_equal(f.rgb, rgb)
    np.testing.assert_allclose(f.depth_m, depth, atol=SCALE / 2 + 1e-7)
    assert f.depth_m.dtype == np.float32 and f.serial == "SOFTWARE-D455"


def _expected_aligned(depth):
    """Forward-warp the depth image into the colour camera with a z-buffer (what rs.align does)."""
    v, u = np.nonzero(depth > 0)
    z = depth[v, u].astype(float)
    p = np.stack([(u - DEPTH.cx) / DEPTH.fx * z, (v - DEPTH.cy) / DEPTH.fy * z, z]) + X_ColorDepth[:3, 3:4]
    uc = np.round(p[0] / p[2] * COLOR.fx + COLOR.cx).astype(int)
    vc = np.round(p[1] / p[2] * COLOR.fy + COLOR.cy).astype(int)
    ok = (uc >= 0) & (uc < W) & (vc >= 0) & (vc < H)
    out = np.full((H, W), np.inf)
    np.minimum.at(out, (vc[ok], uc[ok]), p[2][ok])
    out[np.isinf(out)] = 0
    return out


def test_depth_is_aligned_to_colour_and_deprojects_like_librealsense():
    device = SoftwareRGBD(depth_intrinsics=DEPTH, color_intrinsics=COLOR, X_ColorDepth=X_ColorDepth, depth_scale_m=SCALE)
    rgb, depth = scene()
    with RealSenseCamera.from_software(device) as cam:
        device.inject(rgb, depth)
        f = cam.capture()
    assert f.intrinsics.fx == pytest.approx(COLOR.fx)  # the frame lives in the colour camera now
    np.testing.assert_array_equal(f.rgb, rgb)
    expected = _expected_aligned(depth)
    both = (expected > 0) & (f.depth_m > 0)
    assert both.sum() > 0.9 * (expected > 0).sum()
    close = np.abs(f.depth_m[both] - expected[both]) < 0.002
    assert close.mean() > 0.98
    # The box edge moved by fx * 59 mm / 0.7 m ~ 36 px between the imagers.
    edge = int(np.argmax(np.abs(f.depth_m[240] - 0.7) < 0.01))  # first box pixel on the middle row
    x_edge_m = (300 - DEPTH.cx) / DEPTH.fx * 0.7 + 0.059  # the box's left edge, in the colour frame
    assert abs(edge - (x_edge_m / 0.7 * COLOR.fx + COLOR.cx)) <= 2
    assert (f.depth_m[240, edge - 10:edge] == 0).all()  # the occlusion shadow beside it

    # rs.pointcloud on librealsense's own aligned frame agrees with deprojection through our intrinsics.
    device2 = SoftwareRGBD(depth_intrinsics=DEPTH, color_intrinsics=COLOR, X_ColorDepth=X_ColorDepth, depth_scale_m=SCALE)
    with RealSenseCamera.from_software(device2):
        device2.inject(rgb, depth)
        ok, frames = device2.syncer.try_wait_for_frames(2000)
        assert ok
        aligned = rs.align(rs.stream.color).process(frames)
        pc = rs.pointcloud()
        pc.map_to(aligned.get_color_frame())
        xyz = np.asanyarray(pc.calculate(aligned.get_depth_frame()).get_vertices()).view(np.float32).reshape(H, W, 3)
    K = f.intrinsics
    vv, uu = np.mgrid[0:H, 0:W]
    ours = np.stack([(uu - K.cx) / K.fx * f.depth_m, (vv - K.cy) / K.fy * f.depth_m, f.depth_m], axis=-1)
    valid = f.depth_m > 0
    np.testing.assert_allclose(xyz[valid], ours[valid], atol=1e-4)


def test_capture_without_frames_times_out_clearly():
    with RealSenseCamera.from_software(registered(), RealSenseConfig(frame_timeout_s=0.3)) as cam:
        t0 = time.monotonic()
        with pytest.raises(DeviceError, match="within 0.3 s"):
            cam.capture()
        assert time.monotonic() - t0 < 2.0


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "three.db3"
    frames = [scene(k) for k in range(3)]
    n = write_recording(path, frames, depth_intrinsics=DEPTH, color_intrinsics=COLOR, X_ColorDepth=X_ColorDepth,
                        depth_scale_m=SCALE, serial="REC-0001")
    assert n == 3
    return path, frames


def test_recording_plays_back_through_the_pipeline(recording):
    path, frames = recording
    with RealSenseCamera.from_file(path) as cam:
        assert cam.serial == "REC-0001"
        assert cam.intrinsics.fx == pytest.approx(COLOR.fx) and cam.intrinsics.depth_scale_m == pytest.approx(SCALE)
        got = [cam.capture() for _ in range(3)]
        with pytest.raises(RecordingEndedError, match="ended after 3 frames"):
            cam.capture()
    for f, (rgb, depth) in zip(got, frames):
        np.testing.assert_array_equal(f.rgb, rgb)
        expected = _expected_aligned(depth)
        both = (expected > 0) & (f.depth_m > 0)
        assert (np.abs(f.depth_m[both] - expected[both]) < 0.002).mean() > 0.98


def test_recording_as_a_live_device_and_unknown_serials(recording):
    path, frames = recording
    ctx = rs.context()
    loaded = ctx.load_device(str(path))  # listed by ctx.query_devices() like a plugged-in camera, while held
    cfg = RealSenseConfig(warmup_frames=1)
    with RealSenseCamera.from_serial(None, cfg, context=ctx) as cam:  # the only camera present
        f = cam.capture()
        assert cam.serial == "REC-0001" and f.rgb.shape == (H, W, 3)
    assert loaded
    with pytest.raises(DeviceError, match=r"'123456789012' is not connected; connected RealSense cameras: REC-0001"):
        RealSenseCamera.from_serial("123456789012", cfg, context=ctx).connect()


def test_no_camera_at_all_says_so():
    empty = rs.context()
    if empty.query_devices().size():
        pytest.skip("a RealSense camera is plugged in")
    with pytest.raises(DeviceError, match="no RealSense camera is connected"):
        RealSenseCamera.from_serial("123", context=empty).connect()


@pytest.mark.parametrize("case", ["no_frames", "missing_colour", "truncated", "not_a_recording", "missing_file",
                                  "wrong_suffix"])
def test_bad_recordings_fail_clearly_and_fast(case, recording, tmp_path):
    good, _ = recording
    path = tmp_path / "bad.db3"
    if case == "no_frames":
        write_recording(path, [], depth_intrinsics=COLOR, color_intrinsics=COLOR)
        error, pattern = DeviceError, "holds no streams|has no frames"
    elif case == "missing_colour":
        write_recording(path, [scene()] * 2, depth_intrinsics=COLOR, color_intrinsics=COLOR, streams=("depth",))
        error, pattern = DeviceError, "has no colour stream \\(it has: depth\\)"
    elif case == "truncated":
        data = good.read_bytes()
        path.write_bytes(data[: len(data) * 2 // 3])
        error, pattern = DeviceError, "cannot play .*truncated"
    elif case == "not_a_recording":
        path.write_bytes(b"\x00garbage" * 100)
        error, pattern = DeviceError, "not a RealSense recording"
    elif case == "missing_file":
        error, pattern = ConfigError, "does not exist"
    else:
        path = tmp_path / "frames.mp4"
        path.write_bytes(b"x")
        error, pattern = ConfigError, "expected a .bag or .db3"
    t0 = time.monotonic()
    with pytest.raises(error, match=pattern):
        with RealSenseCamera.from_file(path, RealSenseConfig(frame_timeout_s=1.0)) as cam:
            while True:
                cam.capture()
    assert time.monotonic() - t0 < 5.0

"""Frames rendered by the Drake station go through librealsense (software device and a `.db3`
recording) and come back as the same Observation fields the sim camera gives."""

import numpy as np
import pytest

from racer_real.contracts import Observation
from racer_real.hardware.realsense_camera import RealSenseCamera
from racer_real.hardware.recording import SoftwareRGBD, write_recording

pytest.importorskip("pyrealsense2")


@pytest.fixture(scope="module")
def rendered():
    from racer_real.station import DrakeStation, load_scenario

    station = DrakeStation(load_scenario(), task="pick_and_place_fruit", seed=0)
    rgb, depth = station.camera.render_ideal()
    return station, rgb, depth


def _check(frame, station, rgb, depth):
    K = station.camera.intrinsics
    assert (frame.intrinsics.fx, frame.intrinsics.fy, frame.intrinsics.cx, frame.intrinsics.cy) == pytest.approx(
        (K.fx, K.fy, K.cx, K.cy), rel=1e-6)
    np.testing.assert_array_equal(frame.rgb, rgb)
    finite = np.isfinite(depth)  # Drake: +inf beyond the far clip; the contract: 0 = invalid
    np.testing.assert_allclose(frame.depth_m[finite], depth[finite], atol=0.5e-4 + 1e-6)
    assert (frame.depth_m[~finite] == 0).all()
    obs = Observation.from_parts(frame, station.arm.get_state(), station.X_BaseCamera, "sim:ground_truth")
    assert obs.depth_m.dtype == np.float32 and obs.rgb.shape == (K.height_px, K.width_px, 3)


def test_station_frames_through_software_device_and_recording(rendered, tmp_path):
    station, rgb, depth = rendered
    K = station.camera.intrinsics
    device = SoftwareRGBD(depth_intrinsics=K, color_intrinsics=K, depth_scale_m=1e-4, serial=station.camera.serial)
    with RealSenseCamera.from_software(device) as cam:
        device.inject(rgb, depth)
        _check(cam.capture(), station, rgb, depth)
    path = write_recording(tmp_path / "station.db3", [(rgb, depth)] * 2, depth_intrinsics=K, color_intrinsics=K,
                           depth_scale_m=1e-4, serial=station.camera.serial)
    assert path == 2
    with RealSenseCamera.from_file(tmp_path / "station.db3") as cam:
        frame = cam.capture()
        assert cam.serial == station.camera.serial
        _check(frame, station, rgb, depth)

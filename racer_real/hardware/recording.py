"""RGB-D frames from numpy into librealsense: a software D455 and `.db3` recordings of it.

`SoftwareRGBD` is an `rs.software_device` with a depth (z16) and a colour (rgb8) stream, the
device's own depth units and depth-to-colour extrinsics; injected frames come out of an
`rs.syncer` as real framesets, so `RealSenseCamera` runs its real align / convert path on them.
`write_recording` records such frames with `rs.recorder`, giving a file that plays back through
`rs.pipeline` exactly as a recording made with the RealSense tools (`--camera-file`). The Drake
station's renders go through here to test the camera path against a known scene.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from racer_real.contracts import CameraIntrinsics
from racer_real.errors import ConfigError, DeviceError

logger = logging.getLogger(__name__)

STREAMS = ("depth", "color")


def import_pyrealsense2():
    try:
        import pyrealsense2 as rs
    except ImportError as e:
        raise DeviceError("pyrealsense2 is not installed (or libusb-1.0 is missing): pip install "
                          f"'racer_real[real]' and apt-get install libusb-1.0-0 ({e})") from None
    return rs


def rs_intrinsics(rs, intrinsics: CameraIntrinsics):
    out = rs.intrinsics()
    out.width, out.height = intrinsics.width_px, intrinsics.height_px
    out.fx, out.fy, out.ppx, out.ppy = intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy
    out.model = rs.distortion.brown_conrady
    out.coeffs = [float(c) for c in intrinsics.distortion]
    return out


class SoftwareRGBD:
    """A software RealSense device fed with numpy RGB-D frames.

    depth_intrinsics / color_intrinsics: the two imagers; X_ColorDepth: the depth camera's pose in
    the colour camera's frame (identity when the frames are already registered); depth_scale_m:
    metres per z16 unit, published as the sensor's `depth_units` option as a D455 does.
    """

    def __init__(self, *, depth_intrinsics: CameraIntrinsics, color_intrinsics: CameraIntrinsics,
                 X_ColorDepth: np.ndarray | None = None, depth_scale_m: float = 0.001, fps: int = 30,
                 serial: str = "SOFTWARE-D455", streams: tuple[str, ...] = STREAMS):
        rs = self._rs = import_pyrealsense2()
        unknown = set(streams) - set(STREAMS)
        if unknown or not streams:
            raise ConfigError(f"streams must be a non-empty subset of {STREAMS}, got {streams}")
        self.streams, self.fps, self.serial = tuple(streams), fps, serial
        self.depth_scale_m = depth_scale_m
        self.device = rs.software_device()
        self.device.register_info(rs.camera_info.serial_number, serial)
        self.device.register_info(rs.camera_info.name, "Software D455 (racer_real)")
        self._sensors, self._profiles = {}, {}
        for uid, (name, intr) in enumerate((("depth", depth_intrinsics), ("color", color_intrinsics))):
            if name not in streams:
                continue
            sensor = self.device.add_sensor("Stereo Module" if name == "depth" else "RGB Camera")
            vs = rs.video_stream()
            vs.type = rs.stream.depth if name == "depth" else rs.stream.color
            vs.index, vs.uid, vs.fps = 0, uid, fps
            vs.width, vs.height = intr.width_px, intr.height_px
            vs.bpp, vs.fmt = (2, rs.format.z16) if name == "depth" else (3, rs.format.rgb8)
            vs.intrinsics = rs_intrinsics(rs, intr)
            self._profiles[name] = sensor.add_video_stream(vs)
            self._sensors[name] = sensor
            if name == "depth":
                sensor.add_read_only_option(rs.option.depth_units, depth_scale_m)
        if len(self._profiles) == 2:
            X = np.eye(4) if X_ColorDepth is None else np.asarray(X_ColorDepth, dtype=float)
            ext = rs.extrinsics()
            ext.rotation = [float(v) for v in X[:3, :3].flatten(order="F")]  # librealsense: column-major
            ext.translation = [float(v) for v in X[:3, 3]]
            self._profiles["depth"].register_extrinsics_to(self._profiles["color"], ext)
        self.device.create_matcher(rs.matchers.default)
        self.syncer = rs.syncer()
        self._intrinsics = {"depth": depth_intrinsics, "color": color_intrinsics}
        self._frame_number = 0
        self._started = False

    def profile(self, name: str):
        """The `rs.video_stream_profile` of the "depth" or "color" stream."""
        return self._profiles[name].as_video_stream_profile()

    def depth_units(self) -> float:
        """Metres per depth unit, as the depth sensor reports it."""
        return float(self._sensors["depth"].get_option(self._rs.option.depth_units))

    def start(self) -> None:
        if self._started:
            return
        for name, sensor in self._sensors.items():
            sensor.open(self._profiles[name])
        for sensor in self._sensors.values():
            sensor.start(self.syncer)
        self._started = True

    def stop(self) -> None:
        if not self._started:
            return
        self._started = False
        for sensor in self._sensors.values():
            sensor.stop()
        for sensor in self._sensors.values():
            sensor.close()

    def inject(self, rgb: np.ndarray | None, depth_m: np.ndarray | None, timestamp_s: float | None = None) -> None:
        """Push one RGB-D frame (depth in metres, 0 or non-finite = invalid) into the device."""
        rs = self._rs
        if not self._started:
            self.start()
        ts_ms = (self._frame_number / self.fps if timestamp_s is None else timestamp_s) * 1000.0
        for name, image in (("depth", depth_m), ("color", rgb)):
            if name not in self._sensors:
                continue
            intr = self._intrinsics[name]
            if name == "depth":
                d = np.nan_to_num(np.asarray(depth_m, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
                pixels = np.clip(np.round(d / self.depth_scale_m), 0, 65535).astype(np.uint16)
                shape = (intr.height_px, intr.width_px)
            else:
                pixels = np.ascontiguousarray(rgb, dtype=np.uint8)
                shape = (intr.height_px, intr.width_px, 3)
            if pixels.shape != shape:
                raise ValueError(f"{name} frame must be {shape}, got {pixels.shape}")
            frame = rs.software_video_frame()
            frame.pixels = np.ascontiguousarray(pixels)
            frame.bpp = 2 if name == "depth" else 3
            frame.stride = frame.bpp * intr.width_px
            frame.timestamp = ts_ms
            frame.domain = rs.timestamp_domain.hardware_clock
            frame.frame_number = self._frame_number
            frame.profile = self._profiles[name].as_video_stream_profile()
            self._sensors[name].on_video_frame(frame)
        self._frame_number += 1


def write_recording(path: str | Path, frames: Iterable[tuple[np.ndarray, np.ndarray]], **device_kwargs) -> int:
    """Record (rgb, depth_m) frames to a RealSense `.db3` file; returns the number of frames written.

    `device_kwargs` are `SoftwareRGBD`'s (intrinsics, extrinsics, depth scale, fps, serial, streams)."""
    rs = import_pyrealsense2()
    path = Path(path)
    if path.suffix != ".db3":
        raise ConfigError(f"rs.recorder in pyrealsense2 2.5x writes .db3 files; name the recording *.db3, got {path}")
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.exists():
        path.unlink()
    device = SoftwareRGBD(**device_kwargs)
    recorder = rs.recorder(str(path), device.device)
    count = 0
    try:
        device.start()
        for rgb, depth_m in frames:
            device.inject(rgb, depth_m)
            # Drain the syncer so its queue stays short; the recorder has the frames already.
            device.syncer.poll_for_frames()
            count += 1
    finally:
        device.stop()
        del recorder  # the file is finalised when the recorder goes
    logger.info("wrote %d frames to %s", count, path)
    return count

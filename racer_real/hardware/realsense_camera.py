"""`RealSenseCamera`: a RealSense D455 (or a recording of one) behind the `Camera` contract.

Depth (z16) is aligned to colour with `rs.align`, so the frame's intrinsics are the colour
imager's, read from the device (or the recording), as is the depth scale (the depth sensor's
`depth_units`): nothing is hard-coded. The same code runs on a live camera
(`RealSenseCamera.from_serial`), on a `.bag` / `.db3` recording (`RealSenseCamera.from_file`,
the `--camera-file` flag) and on frames injected into a software device (`from_software`).
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np

from racer_real.contracts import Camera, CameraFrame, CameraIntrinsics
from racer_real.errors import ConfigError, DeviceError
from racer_real.hardware.realsense_sources import FileSource, FrameSource, LiveSource, SoftwareSource, StreamRequest
from racer_real.hardware.recording import SoftwareRGBD, import_pyrealsense2

logger = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True, kw_only=True)
class RealSenseConfig:
    """How frames are read from a RealSense camera."""

    streams: StreamRequest = StreamRequest()  # modes asked of a live camera (recordings bring their own)
    warmup_frames: int = 30  # framesets dropped after start while auto-exposure settles (live only)
    frame_timeout_s: float = 2.0  # capture() raises DeviceError when no frameset comes within this
    hardware_reset: bool = False  # reset the camera over USB before streaming (clears a wedged firmware)

    def __post_init__(self):
        if self.warmup_frames < 0:
            raise ConfigError(f"warmup_frames must be >= 0, got {self.warmup_frames}")
        if self.frame_timeout_s <= 0:
            raise ConfigError(f"frame_timeout_s must be positive, got {self.frame_timeout_s}")


def intrinsics_from_profile(rs, profile, depth_scale_m: float) -> CameraIntrinsics:
    i = profile.get_intrinsics()
    coeffs = tuple(float(c) for c in i.coeffs[:5])
    if i.model not in (rs.distortion.none, rs.distortion.brown_conrady, rs.distortion.inverse_brown_conrady):
        logger.warning("colour distortion model %s is not OpenCV's; coefficients are passed as they are", i.model)
    return CameraIntrinsics(width_px=i.width, height_px=i.height, fx=i.fx, fy=i.fy, cx=i.ppx, cy=i.ppy,
                            distortion=coeffs, depth_scale_m=float(depth_scale_m))


class RealSenseCamera(Camera):
    """Depth aligned to colour, in metres, from any `FrameSource`."""

    def __init__(self, source: FrameSource, config: RealSenseConfig = RealSenseConfig()):
        self.config = config
        self._source = source
        self._rs = None
        self._align = None
        self._intrinsics: CameraIntrinsics | None = None
        self._registered = False

    # --- constructors -------------------------------------------------------------------------

    @classmethod
    def from_serial(cls, serial: str | None = None, config: RealSenseConfig = RealSenseConfig(),
                    context=None) -> "RealSenseCamera":
        """A live camera; `serial=None` takes the only one connected. `context`: the `rs.context` to search."""
        return cls(LiveSource(serial, config.streams, hardware_reset=config.hardware_reset, context=context), config)

    @classmethod
    def from_file(cls, path: str | Path, config: RealSenseConfig = RealSenseConfig()) -> "RealSenseCamera":
        """A `.bag` / `.db3` recording, played once without warm-up (its first frame is kept)."""
        return cls(FileSource(path), dataclasses.replace(config, warmup_frames=0))

    @classmethod
    def from_software(cls, device: SoftwareRGBD, config: RealSenseConfig = RealSenseConfig()) -> "RealSenseCamera":
        """Frames injected into a software device (no warm-up: each injected frame is wanted)."""
        return cls(SoftwareSource(device), dataclasses.replace(config, warmup_frames=0))

    # --- Device -------------------------------------------------------------------------------

    @property
    def is_connected(self) -> bool:
        return self._align is not None

    def connect(self) -> None:
        if self.is_connected:
            return
        rs = self._rs = import_pyrealsense2()
        depth_profile, color_profile, depth_scale = self._source.start()
        self._intrinsics = intrinsics_from_profile(rs, color_profile, depth_scale)
        # rs.align leaves pinholes even between identical imagers; skip it when depth is already registered.
        self._registered = _is_registered(depth_profile, color_profile)
        self._align = rs.align(rs.stream.color)
        try:
            for _ in range(self.config.warmup_frames):
                self._source.wait(self.config.frame_timeout_s)
        except BaseException:
            self.disconnect()
            raise
        logger.info("camera %s streaming", self._source.description)

    def disconnect(self) -> None:
        if self._align is None:
            return
        self._align = None
        self._source.stop()

    # --- Camera -------------------------------------------------------------------------------

    @property
    def serial(self) -> str:
        return self._source.serial

    @property
    def intrinsics(self) -> CameraIntrinsics:
        """Intrinsics of the colour image the depth is aligned to, and the depth scale, from the device."""
        self._require_connected()
        return self._intrinsics

    def capture(self) -> CameraFrame:
        self._require_connected()
        rs = self._rs
        frames = self._source.wait(self.config.frame_timeout_s)
        aligned = frames if self._registered else self._align.process(frames)
        depth, color = aligned.get_depth_frame(), aligned.get_color_frame()
        if not depth or not color:
            raise DeviceError(f"{self._source.description} gave a frameset without depth or colour after alignment")
        scale = depth.get_units()  # the depth sensor's depth_units, carried by each frame
        if abs(scale - self._intrinsics.depth_scale_m) > 1e-12:  # the units option changed while streaming
            self._intrinsics = dataclasses.replace(self._intrinsics, depth_scale_m=float(scale))
        raw = np.asanyarray(depth.get_data())  # (H, W) uint16
        depth_m = raw.astype(np.float32) * np.float32(scale)
        rgb = _to_rgb(rs, color)
        return CameraFrame(rgb=rgb, depth_m=depth_m, intrinsics=self._intrinsics,
                           timestamp_s=frames.get_timestamp() / 1000.0, serial=self.serial)


def _is_registered(depth_profile, color_profile) -> bool:
    """Depth and colour share intrinsics and the depth-to-colour extrinsics are the identity."""
    di, ci = depth_profile.get_intrinsics(), color_profile.get_intrinsics()
    same = (di.width, di.height) == (ci.width, ci.height) and np.allclose(
        [di.fx, di.fy, di.ppx, di.ppy, *di.coeffs], [ci.fx, ci.fy, ci.ppx, ci.ppy, *ci.coeffs], atol=1e-6)
    ext = depth_profile.get_extrinsics_to(color_profile)
    return bool(same and np.allclose(ext.rotation, np.eye(3).flatten(), atol=1e-9)
                and np.allclose(ext.translation, 0.0, atol=1e-9))


def _to_rgb(rs, color) -> np.ndarray:
    """(H, W, 3) uint8 RGB from the colour formats RealSense recordings hold."""
    data = np.asanyarray(color.get_data())
    fmt = color.get_profile().format()
    if fmt == rs.format.rgb8:
        return np.array(data, dtype=np.uint8)
    if fmt == rs.format.bgr8:
        return np.ascontiguousarray(data[..., ::-1])
    if fmt == rs.format.rgba8:
        return np.ascontiguousarray(data[..., :3])
    if fmt == rs.format.bgra8:
        return np.ascontiguousarray(data[..., 2::-1])
    if fmt == rs.format.yuyv:
        import cv2

        return cv2.cvtColor(np.asarray(data).reshape(color.get_height(), color.get_width(), 2), cv2.COLOR_YUV2RGB_YUYV)
    raise DeviceError(f"colour format {fmt} is not supported: stream rgb8, bgr8, rgba8, bgra8 or yuyv")

"""Where `RealSenseCamera`'s framesets come from: a live camera, a recording, or a software device.

Each source opens its device, says which colour profile and depth scale the device reports, and
hands out framesets holding one depth and one colour frame, with a bounded wait: a missing
camera, a bad recording or a stalled stream is a `DeviceError` that says what to do, never a hang.
"""

from __future__ import annotations

import abc
import dataclasses
import logging
import time
from pathlib import Path

import numpy as np

from racer_real.errors import ConfigError, DeviceError
from racer_real.hardware.recording import SoftwareRGBD, import_pyrealsense2

logger = logging.getLogger(__name__)

RECORDING_SUFFIXES = (".bag", ".db3")


class RecordingEndedError(DeviceError):
    """A recording played back to its end: no more frames will come."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class StreamRequest:
    """The streams a live camera is asked for (a recording brings its own)."""

    depth_width_px: int = 848  # D455's best depth mode is 848x480
    depth_height_px: int = 480
    color_width_px: int = 848
    color_height_px: int = 480
    fps: int = 30


class FrameSource(abc.ABC):
    """Opens a device and yields framesets with a depth and a colour frame."""

    serial: str = ""
    description: str = ""

    @abc.abstractmethod
    def start(self):
        """Open the device; return its depth and colour `rs.video_stream_profile`s and depth scale (m/unit)."""

    @abc.abstractmethod
    def wait(self, timeout_s: float):
        """The next `rs.composite_frame` holding depth and colour; `DeviceError` after timeout_s."""

    @abc.abstractmethod
    def stop(self) -> None:
        """Release the device; safe to call twice."""


def _has_both(rs, frameset) -> bool:
    return bool(frameset.first_or_default(rs.stream.depth)) and bool(frameset.first_or_default(rs.stream.color))


def _profile_and_scale(rs, pipeline_profile):
    depth = pipeline_profile.get_stream(rs.stream.depth).as_video_stream_profile()
    color = pipeline_profile.get_stream(rs.stream.color).as_video_stream_profile()
    return depth, color, pipeline_profile.get_device().first_depth_sensor().get_depth_scale()


def connected_serials(rs, context=None) -> list[str]:
    context = context if context is not None else rs.context()
    return [d.get_info(rs.camera_info.serial_number) for d in context.query_devices()]


class LiveSource(FrameSource):
    """A RealSense camera on USB, picked by serial (or the only one connected)."""

    def __init__(self, serial: str | None, request: StreamRequest, *, hardware_reset: bool = False,
                 reset_timeout_s: float = 15.0, context=None):
        self._rs = import_pyrealsense2()
        # An `rs.context` to search; a fresh one sees the USB cameras (tests pass one holding a recording).
        self._context = context if context is not None else self._rs.context()
        self._request, self._hardware_reset, self._reset_timeout_s = request, hardware_reset, reset_timeout_s
        self.serial = serial or ""
        self._pipeline = None

    def _pick_serial(self) -> str:
        serials = connected_serials(self._rs, self._context)
        if not serials:
            raise DeviceError("no RealSense camera is connected: plug the D455 into a USB 3 port (blue), check "
                              "`rs-enumerate-devices`, or run `python -m racer_real.doctor`")
        if not self.serial:
            if len(serials) > 1:
                raise DeviceError(f"{len(serials)} RealSense cameras are connected ({', '.join(serials)}): "
                                  "pick one with --camera-serial")
            return serials[0]
        if self.serial not in serials:
            raise DeviceError(f"camera serial {self.serial!r} is not connected; connected RealSense cameras: "
                              f"{', '.join(serials)}. Pass one of them with --camera-serial")
        return self.serial

    def _reset(self, serial: str) -> None:
        rs = self._rs
        for device in self._context.query_devices():
            if device.get_info(rs.camera_info.serial_number) == serial:
                device.hardware_reset()
        time.sleep(1.0)  # the camera drops off the bus before it comes back
        deadline = time.monotonic() + self._reset_timeout_s
        while serial not in connected_serials(rs, self._context):
            if time.monotonic() > deadline:
                raise DeviceError(f"camera {serial} did not come back within {self._reset_timeout_s:.0f} s of a "
                                  "hardware reset: replug it")
            time.sleep(0.5)

    def start(self):
        rs, req = self._rs, self._request
        self.serial = self._pick_serial()
        if self._hardware_reset:
            self._reset(self.serial)
        config = rs.config()
        config.enable_device(self.serial)
        config.enable_stream(rs.stream.depth, req.depth_width_px, req.depth_height_px, rs.format.z16, req.fps)
        config.enable_stream(rs.stream.color, req.color_width_px, req.color_height_px, rs.format.rgb8, req.fps)
        pipeline = rs.pipeline(self._context)
        try:
            profile = pipeline.start(config)
        except RuntimeError as e:
            raise DeviceError(
                f"camera {self.serial} cannot stream depth {req.depth_width_px}x{req.depth_height_px} z16 + colour "
                f"{req.color_width_px}x{req.color_height_px} rgb8 at {req.fps} fps: {e}. On USB 2 the D455 offers "
                "fewer modes: use a USB 3 port and cable (`python -m racer_real.doctor` shows the link)") from None
        self._pipeline = pipeline
        self.description = f"RealSense {self.serial}"
        return _profile_and_scale(rs, profile)

    def wait(self, timeout_s: float):
        ok, frames = self._pipeline.try_wait_for_frames(int(timeout_s * 1000))
        if not ok:
            raise DeviceError(f"no frame from camera {self.serial} within {timeout_s:.1f} s: check the USB link "
                              "(or set hardware_reset=True to reset the camera at connect)")
        return frames

    def stop(self) -> None:
        pipeline, self._pipeline = self._pipeline, None
        if pipeline is not None:
            pipeline.stop()


class FileSource(FrameSource):
    """A `.bag` / `.db3` recording played back once, frame by frame (not in real time, so none drop)."""

    _POLL_S = 0.1
    _END_GRACE_S = 0.5

    def __init__(self, path: str | Path):
        self._rs = import_pyrealsense2()
        self.path = Path(path)
        if self.path.suffix not in RECORDING_SUFFIXES:
            raise ConfigError(f"{self.path} is not a RealSense recording: expected a {' or '.join(RECORDING_SUFFIXES)} "
                              "file (from realsense-viewer, rs-record or rs.recorder)")
        if not self.path.is_file():
            raise ConfigError(f"recording {self.path} does not exist")
        self.description = f"recording {self.path}"
        self._pipeline = self._playback = None
        self._frames = 0

    def start(self):
        rs = self._rs
        config = rs.config()
        config.enable_device_from_file(str(self.path), repeat_playback=False)
        pipeline = rs.pipeline()
        try:
            profile = pipeline.start(config)
        except RuntimeError as e:
            if "No streams are selected" in str(e):
                raise DeviceError(f"{self.description} holds no streams (nothing was recorded): record depth and "
                                  "colour again") from None
            raise DeviceError(f"cannot play {self.description}: {e}. The file is truncated, unindexed (a recording "
                              "that was killed before it closed) or not a RealSense recording: record it again") from None
        streams = {s.stream_type() for s in profile.get_streams()}
        missing = [name for name, kind in (("depth", rs.stream.depth), ("colour", rs.stream.color))
                   if kind not in streams]
        if missing:
            pipeline.stop()
            have = ", ".join(sorted(str(s).split(".")[-1] for s in streams)) or "none"
            raise DeviceError(f"{self.description} has no {' and no '.join(missing)} stream (it has: {have}): "
                              "record depth and colour together")
        device = profile.get_device()
        self.serial = device.get_info(rs.camera_info.serial_number) if device.supports(
            rs.camera_info.serial_number) else self.path.stem
        self._playback = device.as_playback()
        self._playback.set_real_time(False)
        self._pipeline = pipeline
        return _profile_and_scale(rs, profile)

    def wait(self, timeout_s: float):
        rs = self._rs
        deadline = time.monotonic() + timeout_s
        while True:
            ok, frames = self._pipeline.try_wait_for_frames(int(self._POLL_S * 1000))
            if ok and _has_both(rs, frames):
                self._frames += 1
                return frames
            if not ok and self._playback.current_status() == rs.playback_status.stopped:
                # The reader stops once the file is read; its last frames may still be in the pipeline.
                ok, frames = self._pipeline.try_wait_for_frames(int(self._END_GRACE_S * 1000))
                if ok and _has_both(rs, frames):
                    self._frames += 1
                    return frames
                what = "has no frames" if self._frames == 0 else f"ended after {self._frames} frames"
                raise RecordingEndedError(f"{self.description} {what}")
            if time.monotonic() > deadline:
                raise DeviceError(f"{self.description} gave no depth + colour frame within {timeout_s:.1f} s: "
                                  "the file is truncated or its streams are not synchronised")

    def stop(self) -> None:
        pipeline, self._pipeline = self._pipeline, None
        if pipeline is not None:
            pipeline.stop()


class SoftwareSource(FrameSource):
    """Frames injected into a `SoftwareRGBD` (tests, benches, the Drake station's renders)."""

    def __init__(self, device: SoftwareRGBD):
        self._rs = import_pyrealsense2()
        if set(device.streams) != {"depth", "color"}:
            raise ConfigError(f"a camera needs depth and colour streams, the software device has {device.streams}")
        self.device = device
        self.serial = device.serial
        self.description = f"software device {device.serial}"

    def start(self):
        self.device.start()
        # The syncer pairs streams only once it has seen both: its first frameset is colour alone.
        # One blank frame, drained here, primes it so each injected frame comes out as a pair.
        depth, color = self.device.profile("depth"), self.device.profile("color")
        self.device.inject(np.zeros((color.height(), color.width(), 3), np.uint8),
                           np.zeros((depth.height(), depth.width()), np.float32))
        self.device.syncer.try_wait_for_frames(200)
        while self.device.syncer.poll_for_frames():
            pass
        return depth, color, self.device.depth_units()

    def wait(self, timeout_s: float):
        deadline = time.monotonic() + timeout_s
        while True:
            remaining_ms = int(max(deadline - time.monotonic(), 0.0) * 1000)
            ok, frames = self.device.syncer.try_wait_for_frames(max(remaining_ms, 1))
            if ok and _has_both(self._rs, frames):
                return frames
            if time.monotonic() >= deadline:
                raise DeviceError(f"no depth + colour frame from {self.description} within {timeout_s:.1f} s: "
                                  "inject a frame first")

    def stop(self) -> None:
        self.device.stop()

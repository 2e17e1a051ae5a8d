"""The simulated D455 behind the `Camera` interface: Drake's VTK renderer + the D455 depth model.

The RgbdSensor's image ports are only computed when evaluated, so nothing renders during the
simulation: `capture()` is the only place that pays for a render.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from pydrake.all import (
    CameraInfo,
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
    RgbdSensor,
    RigidTransform,
)

from racer_real.contracts import Camera, CameraFrame, CameraIntrinsics
from racer_real.station.scenario import CameraScenario

if TYPE_CHECKING:
    from racer_real.station.station import DrakeStation

RENDERER = "vtk"


def add_rgbd_sensor(builder, scene_graph, camera: CameraScenario) -> RgbdSensor:
    if not scene_graph.HasRenderer(RENDERER):
        scene_graph.AddRenderer(RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
    intr = camera.d455.intrinsics()
    # Drake puts pixel centres at +0.5 (pixel i spans [i, i+1]); OpenCV's principal point counts
    # from the centre of pixel 0, so Drake's is half a pixel further.
    info = CameraInfo(intr.width_px, intr.height_px, intr.fx, intr.fy, intr.cx + 0.5, intr.cy + 0.5)
    core = RenderCameraCore(RENDERER, info, ClippingRange(camera.near_clip_m, camera.far_clip_m), RigidTransform())
    sensor = RgbdSensor(scene_graph.world_frame_id(), RigidTransform(camera.X_BaseCamera()),
                        ColorRenderCamera(core, False), DepthRenderCamera(core, DepthRange(camera.near_clip_m,
                                                                                          camera.far_clip_m)))
    builder.AddSystem(sensor)
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    return sensor


class SimCamera(Camera):
    """Renders colour registered to depth (the D455's `rs.align` to depth) and applies its noise."""

    def __init__(self, station: "DrakeStation"):
        self._station = station
        self._config = station.scenario.camera
        self._intrinsics: CameraIntrinsics = self._config.d455.intrinsics()
        self._connected = True
        self._rng = np.random.default_rng(0)

    def reset(self, seed: int | None) -> None:
        self._rng = np.random.default_rng(None if seed is None else seed + 7919)

    def connect(self) -> None:
        self._connected = True

    def disconnect(self) -> None:
        self._connected = False

    @property
    def is_connected(self) -> bool:
        return self._connected

    @property
    def serial(self) -> str:
        return self._config.serial

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self._intrinsics

    def render_ideal(self) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free RGB (H, W, 3) uint8 and depth (H, W) float32 metres (inf where nothing)."""
        s = self._station
        sensor_context = s.rgbd_sensor.GetMyContextFromRoot(s.context)
        rgba = s.rgbd_sensor.color_image_output_port().Eval(sensor_context).data
        depth = s.rgbd_sensor.depth_image_32F_output_port().Eval(sensor_context).data
        return np.ascontiguousarray(rgba[:, :, :3]), np.array(depth[:, :, 0], dtype=np.float32)

    def capture(self) -> CameraFrame:
        self._require_connected()
        rgb, depth = self.render_ideal()
        depth = self._config.d455.apply_depth_noise(depth, self._rng)
        return CameraFrame(rgb=rgb, depth_m=depth, intrinsics=self._intrinsics, timestamp_s=self._station.time,
                           serial=self.serial)

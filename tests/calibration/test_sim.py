"""The calibration in the Drake twin: the board rendered on the flange, the sim arm, the sim D455."""

import json

import numpy as np
import pytest

from racer_real.calibration.attachment import BoardAttachment
from racer_real.calibration.cli import main
from racer_real.calibration.detect import BoardDetector
from racer_real.calibration.solve import pose_error

pytest.importorskip("pydrake")

# Camera placements besides the scenario's default (X Y Z ROLL PITCH YAW; each looks at the table).
PLACEMENTS = [
    None,
    (1.15, 0.55, 0.65, -119.3, 0.0, 128.2),  # front left, higher
    (1.10, -0.60, 0.50, -111.6, 0.0, 47.3),  # front right, lower
    (1.50, 0.15, 0.90, -127.0, 0.0, 98.1),  # far and high
    (0.95, 0.00, 0.45, -118.6, 0.0, 90.0),  # close
]


def test_rendered_board_is_detected_at_its_true_pose(board, intrinsics):
    """The attachment's OBJ + texture renders in Drake's VTK where X_FlangeBoard says it is."""
    from pydrake.all import (AddMultibodyPlantSceneGraph, CameraInfo, ClippingRange, ColorRenderCamera,
                             DepthRange, DepthRenderCamera, DiagramBuilder, MakeRenderEngineVtk, Parser,
                             RenderCameraCore, RenderEngineVtkParams, RgbdSensor, RigidTransform, RollPitchYaw,
                             SceneGraph, SpatialInertia)

    from racer_real.calibration.synthetic import look_at

    attachment = BoardAttachment(board)
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    flange = plant.AddRigidBody("flange", SpatialInertia.SolidBoxWithMass(1.0, 0.1, 0.1, 0.1))
    X_WF = RigidTransform(RollPitchYaw(np.radians([10, 80, 20])), [0.5, 0.05, 0.4])
    plant.WeldFrames(plant.world_frame(), flange.body_frame(), X_WF)
    attachment.add(plant, Parser(plant), flange.body_frame())
    plant.Finalize()
    scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
    X_WC = look_at(np.array([1.3, 0.0, 0.58]), np.array([0.5, 0.0, 0.4]))
    # Drake puts pixel centres at +0.5 where OpenCV puts them at 0.
    info = CameraInfo(848, 480, intrinsics.fx, intrinsics.fy, intrinsics.cx + 0.5, intrinsics.cy + 0.5)
    core = RenderCameraCore("vtk", info, ClippingRange(0.05, 10.0), RigidTransform())
    sensor = builder.AddSystem(RgbdSensor(SceneGraph.world_frame_id(), RigidTransform(X_WC), ColorRenderCamera(core),
                                          DepthRenderCamera(core, DepthRange(0.06, 9.0))))
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    rgb = sensor.color_image_output_port().Eval(sensor.GetMyContextFromRoot(context)).data[:, :, :3].copy()
    detection = BoardDetector(board).detect(rgb, intrinsics)
    assert detection.ok, detection.reason
    X_true = np.linalg.inv(X_WC) @ X_WF.GetAsMatrix4() @ attachment.X_FlangeBoard
    t_mm, r_deg = pose_error(detection.X_CameraBoard, X_true)
    assert t_mm < 3.0 and r_deg < 1.0


def _run_sim(tmp_path, poses, camera_pose=None, seed=0):
    result = tmp_path / "result.json"
    argv = ["--sim", "--poses", str(poses), "--out", str(tmp_path / "sim.yaml"), "--json", str(result),
            "--seed", str(seed), "--quiet", "--no-report"]
    if camera_pose is not None:
        argv += ["--camera-pose", *map(str, camera_pose)]
    code = main(argv)
    return code, json.loads(result.read_text())


def test_sim_calibration_short(tmp_path):
    """The full --sim command with 8 poses (CI); the issue's bound is for 20."""
    code, data = _run_sim(tmp_path, poses=8)
    assert code == 0, data.get("error")
    assert data["poses_used"] >= 7
    assert data["translation_error_mm"] <= 2.0 and data["rotation_error_deg"] <= 0.2, data
    captured = sorted((tmp_path / "sim_capture").glob("pose_*.json"))
    assert len(captured) == 8  # saved for --from-dir
    # Depth (D455 noise model) agrees with the colour-based solution about where the board is.
    assert abs(data["depth_check"]["median_offset_mm"]) < 3.0 and data["depth_check"]["median_angle_deg"] < 1.0


@pytest.mark.slow
@pytest.mark.parametrize("camera_pose", PLACEMENTS)
def test_sim_calibration_20_poses(tmp_path, camera_pose):
    code, data = _run_sim(tmp_path, poses=20, camera_pose=camera_pose)
    assert code == 0, data.get("error")
    assert data["translation_error_mm"] <= 2.0 and data["rotation_error_deg"] <= 0.2, data

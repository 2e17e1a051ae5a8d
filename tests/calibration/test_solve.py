import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from racer_real.calibration.pipeline import calibrate_views, detect_views
from racer_real.calibration.solve import METHODS, SolverConfig, closed_form, invert, pose_error, robot_motions, solve
from racer_real.calibration.synthetic import look_at, synthetic_views
from racer_real.errors import CalibrationError


@pytest.fixture(scope="module")
def e2h_data():
    """18 noisy synthetic views of an eye-to-hand set-up, detected once for the module."""
    from racer_real.calibration.board import load_board
    from racer_real.contracts import CameraIntrinsics

    intrinsics = CameraIntrinsics.from_fov(848, 480, 87.0, 58.0)
    board = load_board("charuco_default")
    X_BaseCamera = look_at(np.array([1.3, 0.1, 0.6]), np.array([0.45, 0.0, 0.15]))
    X_HandBoard = np.eye(4)
    X_HandBoard[:3, :3] = np.diag([1.0, -1.0, -1.0])
    X_HandBoard[:3, 3] = [-0.09, 0.126, 0.03]
    views = synthetic_views(board, intrinsics, invert(X_BaseCamera), X_HandBoard, np.random.default_rng(3), n=18)
    poses, _ = detect_views(views, board, intrinsics)
    return intrinsics, board, X_BaseCamera, views, poses


def test_every_method_recovers_the_camera(e2h_data):
    intrinsics, _, X_BaseCamera, _, poses = e2h_data
    motions = robot_motions(poses, "eye_to_hand")
    for method in METHODS:
        result = closed_form(method, poses, motions, intrinsics)
        assert not result.error, (method, result.error)
        t_mm, r_deg = pose_error(result.X_answer, X_BaseCamera)
        assert t_mm < 5.0 and r_deg < 0.5, (method, t_mm, r_deg)


def test_refined_solution_is_sub_millimetre(e2h_data):
    intrinsics, board, X_BaseCamera, _, poses = e2h_data
    solution = solve(poses, intrinsics, board_square_m=board.square_length_m)
    t_mm, r_deg = pose_error(solution.best.X_answer, X_BaseCamera)
    assert solution.best.method.endswith("+refined")
    assert t_mm < 1.0 and r_deg < 0.1, (t_mm, r_deg)
    assert solution.best.reprojection_rms_px <= min(m.reprojection_rms_px for m in solution.methods) + 1e-9
    assert abs(solution.board_scale - 1) < 0.002
    assert 0 < solution.uncertainty_mm < 2.0


def test_eye_in_hand(intrinsics, board):
    # A wrist camera 6 cm off the flange looking along it; the board lies on the table.
    X_HandCamera = np.eye(4)
    X_HandCamera[:3, :3] = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    X_HandCamera[:3, 3] = [0.05, -0.03, 0.06]
    X_BaseBoard = np.eye(4)
    X_BaseBoard[:3, :3] = np.diag([1.0, -1.0, -1.0])  # printed face up
    X_BaseBoard[:3, 3] = [0.4, 0.1, 0.0]
    rng = np.random.default_rng(4)
    views = synthetic_views(board, intrinsics, invert(X_HandCamera), X_BaseBoard, rng, n=15, mode="eye_in_hand")
    outcome = calibrate_views(views, board, intrinsics, SolverConfig(mode="eye_in_hand"))
    t_mm, r_deg = pose_error(outcome.solution.best.X_answer, X_HandCamera)
    assert t_mm < 1.0 and r_deg < 0.1, (t_mm, r_deg)


def test_fewer_than_three_poses_is_an_error(e2h_data):
    intrinsics, _, _, _, poses = e2h_data
    with pytest.raises(CalibrationError, match="only 2 usable poses"):
        solve(poses[:2], intrinsics)


def test_rotation_about_one_axis_is_degenerate(intrinsics, board, eye_to_hand_truth):
    X_BaseCamera, X_HandBoard = eye_to_hand_truth
    # Board head-on, spun about its own normal (the hand's z axis) and slid around: one rotation axis.
    T_list = []
    for k, angle in enumerate(np.linspace(-60, 60, 8)):
        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("z", angle, degrees=True).as_matrix()
        centre = np.array([0.03 * np.sin(k), 0.02 * np.cos(k), 0.75 + 0.05 * (k % 3)])
        T[:3, 3] = centre - T[:3, :3] @ board.center_m
        T_list.append(T)
    views = synthetic_views(board, intrinsics, invert(X_BaseCamera), X_HandBoard, np.random.default_rng(5),
                            X_CameraBoard_list=T_list, robot_noise=(0.0, 0.0))
    with pytest.raises(CalibrationError, match="all rotations are about one axis"):
        calibrate_views(views, board, intrinsics)


def test_wrong_board_size_in_config_is_caught(intrinsics, board, eye_to_hand_truth):
    X_BaseCamera, X_HandBoard = eye_to_hand_truth
    # The YAML says 36 mm squares but the printer scaled the page to 97 %.
    printed = dataclasses.replace(board, square_length_m=board.square_length_m * 0.97,
                                  marker_length_m=board.marker_length_m * 0.97, margin_m=board.margin_m * 0.97)
    views = synthetic_views(printed, intrinsics, invert(X_BaseCamera), X_HandBoard, np.random.default_rng(6), n=12)
    with pytest.raises(CalibrationError, match=r"9[67]\.\d% of its configured size.*3[45]\.\d\d mm"):
        calibrate_views(views, board, intrinsics)


def test_wrong_square_count_in_config_is_a_clear_error(intrinsics, board, eye_to_hand_truth):
    X_BaseCamera, X_HandBoard = eye_to_hand_truth
    views = synthetic_views(board, intrinsics, invert(X_BaseCamera), X_HandBoard, np.random.default_rng(7), n=6)
    wrong = dataclasses.replace(board, squares_x=7, squares_y=5)
    with pytest.raises(CalibrationError):
        calibrate_views(views, wrong, intrinsics)


def test_mismatched_robot_pose_is_dropped_as_outlier(e2h_data):
    intrinsics, board, X_BaseCamera, views, _ = e2h_data
    bad = list(views)
    X = bad[4].X_BaseHand.copy()
    X[:3, 3] += [0.0, 0.02, 0.0]  # one O_T_EE logged from the wrong moment
    bad[4] = dataclasses.replace(bad[4], X_BaseHand=X)
    outcome = calibrate_views(bad, board, intrinsics)
    assert "pose_004" in {v.name for v in outcome.skipped}
    t_mm, r_deg = pose_error(outcome.solution.best.X_answer, X_BaseCamera)
    assert t_mm < 1.0 and r_deg < 0.1

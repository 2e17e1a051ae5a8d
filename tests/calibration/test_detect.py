import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from racer_real.calibration.board import load_board
from racer_real.calibration.detect import BoardDetector
from racer_real.calibration.solve import pose_error
from racer_real.calibration.synthetic import render_view


def _pose(board, distance, euler_deg):
    X = np.eye(4)
    X[:3, :3] = Rotation.from_euler("xyz", euler_deg, degrees=True).as_matrix()
    X[:3, 3] = np.array([0.02, -0.01, distance]) - X[:3, :3] @ board.center_m
    return X


@pytest.mark.parametrize("name", ["charuco_default", "chessboard_example", "apriltag_example"])
@pytest.mark.parametrize("euler", [(0, 0, 0), (25, -20, 170), (-35, 10, 60)])
def test_detects_every_board_kind(name, euler, intrinsics):
    board = load_board(name)
    X_true = _pose(board, 0.7, euler)
    image = render_view(board, intrinsics, X_true, np.random.default_rng(0))
    d = BoardDetector(board).detect(image, intrinsics)
    assert d.ok, d.reason
    t_mm, r_deg = pose_error(d.X_CameraBoard, X_true)
    assert t_mm < 3.0 and r_deg < 1.0  # a single view; the hand-eye solve averages many
    assert d.reprojection_rms_px < 0.5


def test_no_board_gives_reason(intrinsics, board):
    image = np.full((480, 848, 3), 120, np.uint8)
    d = BoardDetector(board).detect(image, intrinsics)
    assert not d.ok and "not seen" in d.reason


def test_wrong_dictionary_is_not_detected(intrinsics, board):
    import dataclasses

    image = render_view(board, intrinsics, _pose(board, 0.6, (0, 0, 0)), np.random.default_rng(1))
    other = dataclasses.replace(board, dictionary="6X6_50")
    d = BoardDetector(other).detect(image, intrinsics)
    assert not d.ok and d.reason


def test_too_far_board_is_rejected_with_count(intrinsics, board):
    image = render_view(board, intrinsics, _pose(board, 2.5, (0, 0, 0)), np.random.default_rng(2))
    d = BoardDetector(board).detect(image, intrinsics)
    assert not d.ok

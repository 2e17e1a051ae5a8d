import numpy as np
import pytest

from racer_real.calibration.board import load_board
from racer_real.calibration.synthetic import look_at
from racer_real.contracts import CameraIntrinsics


@pytest.fixture
def intrinsics():
    return CameraIntrinsics.from_fov(848, 480, 87.0, 58.0)  # the D455 depth-aligned stream


@pytest.fixture
def board():
    return load_board("charuco_default")


@pytest.fixture
def eye_to_hand_truth():
    """(X_BaseCamera, X_HandBoard) of a front camera and a board held out of the hand."""
    X_BaseCamera = look_at(np.array([1.3, 0.1, 0.6]), np.array([0.45, 0.0, 0.15]))
    X_HandBoard = np.eye(4)
    X_HandBoard[:3, :3] = np.diag([1.0, -1.0, -1.0])
    X_HandBoard[:3, 3] = [-0.09, 0.126, 0.03]
    return X_BaseCamera, X_HandBoard

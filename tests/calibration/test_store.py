import datetime as dt
import json
import logging

import numpy as np
import pytest

from racer_real.calibration.store import (
    CaptureWriter, load_calibration, parse_pose_matrix, read_capture_dir, write_calibration,
)
from racer_real.calibration.synthetic import look_at
from racer_real.errors import CalibrationError


def _write(path, intrinsics, serial="123", now=None):
    X = look_at(np.array([1.3, 0.0, 0.6]), np.array([0.4, 0.0, 0.1]))
    write_calibration(path, camera_serial=serial, mode="eye_to_hand", X=X, intrinsics=intrinsics, method="park+refined",
                      residuals={"translation_mm": 0.5, "rotation_deg": 0.05, "reprojection_px": 0.3},
                      uncertainty={"translation_mm": 0.1, "rotation_deg": 0.01}, num_poses=20, now=now)
    return X


def test_round_trip(tmp_path, intrinsics):
    X = _write(tmp_path / "123.yaml", intrinsics)
    record = load_calibration(tmp_path / "123.yaml", expected_serial="123")
    np.testing.assert_allclose(record.X_BaseCamera, X, atol=1e-8)
    assert record.intrinsics == intrinsics and record.num_poses == 20 and not record.warnings
    assert not list(tmp_path.glob(".*.tmp"))  # the atomic write leaves no temp file


def test_stale_and_mismatched_files_warn(tmp_path, intrinsics, caplog):
    old = dt.datetime.now(dt.timezone.utc) - dt.timedelta(days=90)
    _write(tmp_path / "123.yaml", intrinsics, now=old)
    with caplog.at_level(logging.WARNING):
        record = load_calibration(tmp_path / "123.yaml", expected_serial="999", max_age_days=30)
    assert any("90 days old" in w for w in record.warnings)
    assert any("'999'" in w for w in record.warnings)
    assert "days old" in caplog.text
    with pytest.raises(CalibrationError, match="made for camera"):
        load_calibration(tmp_path / "123.yaml", expected_serial="999", strict=True)


def test_missing_or_corrupt_file(tmp_path):
    with pytest.raises(CalibrationError, match="run `python -m racer_real.calibrate`"):
        load_calibration(tmp_path / "nope.yaml")
    (tmp_path / "bad.yaml").write_text("mode: eye_to_hand\nX_BaseCamera: [[1, 2]]\n")
    with pytest.raises(CalibrationError, match="not a valid calibration"):
        load_calibration(tmp_path / "bad.yaml")


def test_o_t_ee_layouts():
    X = look_at(np.array([0.5, 0.1, 0.4]), np.array([0.6, 0.2, 0.0]))
    np.testing.assert_allclose(parse_pose_matrix(X.reshape(-1).tolist(), "row"), X)
    np.testing.assert_allclose(parse_pose_matrix(X.T.reshape(-1).tolist(), "libfranka"), X)  # column-major
    np.testing.assert_allclose(parse_pose_matrix(X.tolist(), "nested"), X)
    mm = X.copy()
    mm[:3, 3] *= 1000
    with pytest.raises(CalibrationError, match="millimetres"):
        parse_pose_matrix(mm.tolist(), "mm")
    with pytest.raises(CalibrationError, match="16 numbers"):
        parse_pose_matrix([1, 2, 3], "short")


def test_panda_user_layout_is_read(tmp_path, intrinsics, board):
    import cv2

    X = look_at(np.array([0.5, 0.1, 0.4]), np.array([0.6, 0.2, 0.0]))
    for i in range(3):
        cv2.imwrite(str(tmp_path / f"{i}.jpg"), np.zeros((480, 848, 3), np.uint8))
        (tmp_path / f"{i}.json").write_text(json.dumps({"O_T_EE": X.T.reshape(-1).tolist()}))
    (tmp_path / "camera.json").write_text(json.dumps({"K": intrinsics.matrix.tolist(), "D": [0, 0, 0, 0, 0]}))
    capture = read_capture_dir(tmp_path)
    assert len(capture.poses) == 3 and capture.board is None
    np.testing.assert_allclose(capture.poses[0].X_BaseHand, X)
    np.testing.assert_allclose(capture.poses[2].camera_matrix, intrinsics.matrix)


def test_our_layout_round_trips(tmp_path, intrinsics, board):
    writer = CaptureWriter(tmp_path, board, "eye_to_hand", "sn1")
    X = look_at(np.array([0.5, 0.1, 0.4]), np.array([0.6, 0.2, 0.0]))
    writer.add(np.zeros((480, 848, 3), np.uint8), X, intrinsics, np.zeros(7))
    capture = read_capture_dir(tmp_path)
    assert capture.board == board and capture.mode == "eye_to_hand" and capture.camera_serial == "sn1"
    np.testing.assert_allclose(capture.poses[0].X_BaseHand, X)


def test_empty_dir_is_an_error(tmp_path):
    with pytest.raises(CalibrationError, match="no pose JSON"):
        read_capture_dir(tmp_path)

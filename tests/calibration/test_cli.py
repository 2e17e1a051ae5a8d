"""The command end to end on synthetic captures (fast); the twin is in test_sim.py."""

import json

import numpy as np
import pytest

from racer_real.calibration.cli import main
from racer_real.calibration.solve import invert, pose_error
from racer_real.calibration.store import CaptureWriter, load_calibration
from racer_real.calibration.synthetic import synthetic_views


def _capture(folder, board, intrinsics, truth, n, seed=0):
    X_BaseCamera, X_HandBoard = truth
    writer = CaptureWriter(folder, board, "eye_to_hand", "sn-test")
    for view in synthetic_views(board, intrinsics, invert(X_BaseCamera), X_HandBoard, np.random.default_rng(seed), n=n):
        writer.add(view.rgb, view.X_BaseHand, intrinsics)


def test_from_dir_solves_and_reports(tmp_path, board, intrinsics, eye_to_hand_truth):
    _capture(tmp_path / "cap", board, intrinsics, eye_to_hand_truth, n=12)
    out, result = tmp_path / "sn-test.yaml", tmp_path / "result.json"
    assert main(["--from-dir", str(tmp_path / "cap"), "--out", str(out), "--json", str(result), "--quiet"]) == 0
    record = load_calibration(out, expected_serial="sn-test")
    t_mm, r_deg = pose_error(record.X_BaseCamera, eye_to_hand_truth[0])
    assert t_mm < 1.0 and r_deg < 0.1
    data = json.loads(result.read_text())
    assert data["ok"] and data["poses_used"] == 12 and len(data["methods"]) == 8
    assert (tmp_path / "sn-test_report" / "overlays.png").stat().st_size > 10_000
    assert (tmp_path / "sn-test_report" / "residuals.png").stat().st_size > 10_000


def test_board_never_visible_fails_without_writing(tmp_path, board, intrinsics):
    writer = CaptureWriter(tmp_path / "cap", board, "eye_to_hand", "sn-test")
    for i in range(5):
        X = np.eye(4)
        X[:3, 3] = [0.4, 0.1 * i, 0.3]
        writer.add(np.full((480, 848, 3), 90, np.uint8), X, intrinsics)
    out, result = tmp_path / "cal.yaml", tmp_path / "result.json"
    assert main(["--from-dir", str(tmp_path / "cap"), "--out", str(out), "--json", str(result), "--quiet"]) == 1
    assert not out.exists()
    data = json.loads(result.read_text())
    assert not data["ok"] and "not usable in any of the 5 images" in data["error"]


def test_too_few_usable_poses(tmp_path, board, intrinsics, eye_to_hand_truth):
    _capture(tmp_path / "cap", board, intrinsics, eye_to_hand_truth, n=2)
    result = tmp_path / "result.json"
    assert main(["--from-dir", str(tmp_path / "cap"), "--out", str(tmp_path / "c.yaml"), "--json", str(result),
                 "--quiet"]) == 1
    assert "only 2 of 2 poses are usable" in json.loads(result.read_text())["error"]


def test_export_board(tmp_path):
    assert main(["--export-board", str(tmp_path / "b.pdf"), "--json", str(tmp_path / "r.json")]) == 0
    assert (tmp_path / "b.pdf").read_bytes()[:4] == b"%PDF"


def test_help_mentions_sim_and_hardware(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    assert "--sim" in text and "--robot-ip" in text and "--camera-pose" in text and "--from-dir" in text


def test_real_needs_both_ip_and_serial(tmp_path):
    result = tmp_path / "r.json"
    assert main(["--robot-ip", "127.0.0.9", "--json", str(result), "--quiet"]) == 1
    assert "--camera-serial" in json.loads(result.read_text())["error"]

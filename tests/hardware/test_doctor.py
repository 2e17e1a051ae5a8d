"""`python -m racer_real.doctor` on this machine: real sockets, a real librealsense context, a real calibration file."""

import argparse
import json

import numpy as np
import pytest

from racer_real import doctor
from racer_real.calibration.store import write_calibration
from racer_real.contracts import CameraIntrinsics
from racer_real.hardware.recording import write_recording

rs = pytest.importorskip("pyrealsense2")
K = CameraIntrinsics(width_px=64, height_px=48, fx=50.0, fy=50.0, cx=32.0, cy=24.0)


def test_fci_off_fails_with_the_fix_and_json(tmp_path):
    out = tmp_path / "doctor.json"
    rc = doctor.main(["--robot-ip", "127.0.0.2", "--timeout", "0.5", "--json", str(out)])
    report = json.loads(out.read_text())
    assert rc == 1 and report["ok"] is False
    fci = next(c for c in report["checks"] if c["name"] == "arm FCI port 1337")
    assert fci["status"] == "FAIL" and "activate FCI in Desk" in fci["fix"]
    assert any(c["name"] == "gpu" for c in report["checks"])


def test_cameras_and_calibration(tmp_path):
    rec = tmp_path / "cam.db3"
    write_recording(rec, [(np.zeros((48, 64, 3), np.uint8), np.ones((48, 64), np.float32))],
                    depth_intrinsics=K, color_intrinsics=K, serial="CAM-42")
    ctx = rs.context()
    loaded = ctx.load_device(str(rec))
    assert loaded
    write_calibration(tmp_path / "CAM-42.yaml", camera_serial="CAM-42", mode="eye_to_hand", X=np.eye(4), intrinsics=K,
                      method="test", residuals={"translation_mm": 1.0}, uncertainty={}, num_poses=12)
    args = argparse.Namespace(robot_ip=None, timeout=0.5, camera_serial="CAM-42", calibration=None,
                              calibration_dir=str(tmp_path))
    checks = {c.name: c for c in doctor.run_checks(args, camera_context=ctx)}
    assert checks["camera CAM-42"].status == "ok"
    assert checks["calibration"].status == "ok" and "12 poses" in checks["calibration"].detail
    args.camera_serial = "NOPE"
    checks = {c.name: c for c in doctor.run_checks(args, camera_context=ctx)}
    assert checks["camera NOPE"].status == "FAIL" and "connected: CAM-42" in checks["camera NOPE"].detail
    assert checks["calibration"].status == "FAIL"

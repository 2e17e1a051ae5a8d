"""Files: the saved calibration `calibration/<serial>.yaml`, and capture folders.

Calibration file (YAML, written atomically)::

    camera_serial: "123456789"
    mode: eye_to_hand                # or eye_in_hand (then X_HandCamera instead of X_BaseCamera)
    X_BaseCamera: [[...4 rows...]]   # camera pose in panda_link0, metres
    hand_frame: O_T_EE               # which robot frame the poses were in
    intrinsics: {width_px, height_px, fx, fy, cx, cy, distortion}
    method: shah+refined
    residuals: {translation_mm, rotation_deg, reprojection_px}
    uncertainty: {translation_mm, rotation_deg}   # 1 sigma from the refinement
    num_poses: 18
    date: 2026-01-01T12:00:00+00:00

Capture folder (what `calibrate` saves and `--from-dir` reads), the per-pose JSON layout Panda
users share, plus an optional `capture.yaml` naming the board and mode::

    DIR/capture.yaml           # optional: board (BoardConfig fields), mode, camera_serial
    DIR/pose_000.png           # the colour image (any of .png .jpg .jpeg .bmp)
    DIR/pose_000.json          # {"O_T_EE": 16 numbers or a 4x4, "camera_matrix": 3x3, "dist_coeffs": [...]}
    DIR/pose_000_depth.png     # optional: uint16 depth in mm registered to the image ("depth" key in the JSON)
    DIR/camera.json            # optional: camera_matrix / dist_coeffs shared by every pose

`O_T_EE` as 16 numbers may be row-major (as most scripts dump it) or libfranka's own
column-major array: the layout is recognised from where the [0, 0, 0, 1] row sits.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import json
import logging
from pathlib import Path

import numpy as np
import yaml

from racer_real.calibration.board import BoardConfig
from racer_real.config import atomic_write_bytes, atomic_write_text, load_dataclass, to_plain
from racer_real.contracts import CameraIntrinsics
from racer_real.errors import CalibrationError, ConfigError

logger = logging.getLogger(__name__)

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp")
CAPTURE_FORMAT = "racer_real.calibration.capture/1"


@dataclasses.dataclass(frozen=True, kw_only=True)
class CalibrationRecord:
    """A saved calibration, as read back."""

    camera_serial: str
    mode: str
    X: np.ndarray  # X_BaseCamera (eye_to_hand) or X_HandCamera (eye_in_hand)
    intrinsics: CameraIntrinsics
    method: str
    residuals: dict
    uncertainty: dict
    num_poses: int
    date: dt.datetime
    path: Path | None = None
    warnings: tuple[str, ...] = ()

    @property
    def X_BaseCamera(self) -> np.ndarray:
        if self.mode != "eye_to_hand":
            raise CalibrationError(f"{self.path} is an eye-in-hand calibration: it holds X_HandCamera, "
                                   "compose it with the arm's pose to get the camera in the base frame")
        return self.X.copy()


def calibration_path(serial: str, folder: str | Path) -> Path:
    return Path(folder) / f"{serial}.yaml"


def write_calibration(path: str | Path, *, camera_serial: str, mode: str, X: np.ndarray,
                      intrinsics: CameraIntrinsics, method: str, residuals: dict, uncertainty: dict,
                      num_poses: int, extra: dict | None = None, now: dt.datetime | None = None) -> Path:
    key = "X_BaseCamera" if mode == "eye_to_hand" else "X_HandCamera"
    data = {"camera_serial": str(camera_serial), "mode": mode, key: np.round(np.asarray(X), 9).tolist(),
            "hand_frame": "O_T_EE", "intrinsics": to_plain(intrinsics), "method": method,
            "residuals": {k: round(float(v), 5) for k, v in residuals.items()},
            "uncertainty": {k: round(float(v), 5) for k, v in uncertainty.items()},
            "num_poses": int(num_poses),
            "date": (now or dt.datetime.now(dt.timezone.utc)).isoformat(timespec="seconds")}
    data.update(extra or {})
    path = Path(path)
    atomic_write_text(path, yaml.safe_dump(data, sort_keys=False, default_flow_style=None))
    return path


def load_calibration(path: str | Path, expected_serial: str | None = None, max_age_days: float | None = 30.0,
                     now: dt.datetime | None = None, strict: bool = False) -> CalibrationRecord:
    """Read a calibration; stale or serial-mismatched files log a warning (raise when `strict`)."""
    path = Path(path)
    if not path.is_file():
        raise CalibrationError(f"no calibration at {path}; run `python -m racer_real.calibrate` for this camera")
    try:
        data = yaml.safe_load(path.read_text())
        key = "X_BaseCamera" if data["mode"] == "eye_to_hand" else "X_HandCamera"
        X = np.array(data[key], dtype=float)
        intrinsics = load_dataclass(CameraIntrinsics, data["intrinsics"], where=f"{path.name}.intrinsics")
        date = dt.datetime.fromisoformat(str(data["date"]))
    except (KeyError, TypeError, ValueError, yaml.YAMLError) as e:
        raise CalibrationError(f"{path} is not a valid calibration file ({type(e).__name__}: {e}); "
                               "re-run the calibration") from None
    if X.shape != (4, 4) or not np.allclose(X[:3, :3] @ X[:3, :3].T, np.eye(3), atol=1e-5):
        raise CalibrationError(f"{path}: {key} is not a rigid 4x4 transform; re-run the calibration")
    warnings = []
    serial = str(data.get("camera_serial", ""))
    if expected_serial is not None and serial != str(expected_serial):
        warnings.append(f"{path} was made for camera {serial!r} but this camera is {expected_serial!r}: "
                        "calibrate this camera")
    now = now or dt.datetime.now(dt.timezone.utc)
    if date.tzinfo is None:
        date = date.replace(tzinfo=dt.timezone.utc)
    age_days = (now - date).total_seconds() / 86400
    if max_age_days is not None and age_days > max_age_days:
        warnings.append(f"{path} is {age_days:.0f} days old (limit {max_age_days:g}): re-calibrate if the "
                        "camera or its mount may have moved")
    for w in warnings:
        if strict:
            raise CalibrationError(w)
        logger.warning("%s", w)
    return CalibrationRecord(camera_serial=serial, mode=data["mode"], X=X, intrinsics=intrinsics,
                             method=str(data.get("method", "")), residuals=dict(data.get("residuals", {})),
                             uncertainty=dict(data.get("uncertainty", {})), num_poses=int(data.get("num_poses", 0)),
                             date=date, path=path, warnings=tuple(warnings))


# -- capture folders ---------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True, kw_only=True)
class CapturedPose:
    name: str
    image_path: Path
    X_BaseHand: np.ndarray  # (4, 4) O_T_EE
    camera_matrix: np.ndarray | None  # (3, 3) when the JSON carries one
    dist_coeffs: np.ndarray | None
    depth_path: Path | None = None  # uint16 millimetre PNG registered to the image, when captured


@dataclasses.dataclass(frozen=True, kw_only=True)
class CaptureDir:
    poses: tuple[CapturedPose, ...]
    board: BoardConfig | None  # from capture.yaml
    mode: str | None
    camera_serial: str


def parse_pose_matrix(value, where: str) -> np.ndarray:
    """O_T_EE as a nested 4x4 or 16 numbers (row-major or libfranka's column-major)."""
    a = np.asarray(value, dtype=float)
    if a.shape == (4, 4):
        X = a
    elif a.shape == (16,):
        row_major, col_major = a.reshape(4, 4), a.reshape(4, 4).T
        ok_row = np.allclose(row_major[3], [0, 0, 0, 1], atol=1e-6)
        ok_col = np.allclose(col_major[3], [0, 0, 0, 1], atol=1e-6)
        if ok_row and ok_col and not np.allclose(row_major, col_major):
            raise CalibrationError(f"{where}: O_T_EE with zero translation is ambiguous between row- and "
                                   "column-major; write it as a nested 4x4")
        if not (ok_row or ok_col):
            raise CalibrationError(f"{where}: O_T_EE has no [0, 0, 0, 1] row in either layout")
        X = row_major if ok_row else col_major
    else:
        raise CalibrationError(f"{where}: O_T_EE must be 16 numbers or a 4x4, got shape {a.shape}")
    if not np.allclose(X[:3, :3] @ X[:3, :3].T, np.eye(3), atol=1e-4):
        raise CalibrationError(f"{where}: O_T_EE's rotation is not orthonormal; check the matrix layout")
    if np.linalg.norm(X[:3, 3]) > 3.0:
        raise CalibrationError(f"{where}: O_T_EE translation {np.round(X[:3, 3], 3).tolist()} is beyond a "
                               "Panda's reach: it must be in metres, not millimetres")
    return X


def _first(d: dict, keys: tuple[str, ...]):
    for k in keys:
        if k in d:
            return d[k]
    return None


def _camera(d: dict, where: str) -> tuple[np.ndarray | None, np.ndarray | None]:
    K = _first(d, ("camera_matrix", "K", "intrinsics"))
    D = _first(d, ("dist_coeffs", "distortion", "D", "dist"))
    if K is not None:
        K = np.asarray(K, dtype=float).reshape(-1)
        if K.shape != (9,):
            raise CalibrationError(f"{where}: camera_matrix must be 3x3, got {K.size} numbers")
        K = K.reshape(3, 3)
    if D is not None:
        D = np.asarray(D, dtype=float).reshape(-1)
    return K, D


def read_capture_dir(folder: str | Path) -> CaptureDir:
    folder = Path(folder)
    if not folder.is_dir():
        raise CalibrationError(f"--from-dir {folder} is not a folder")
    meta = {}
    if (folder / "capture.yaml").is_file():
        meta = yaml.safe_load((folder / "capture.yaml").read_text()) or {}
    shared_K, shared_D = (None, None)
    if (folder / "camera.json").is_file():
        shared_K, shared_D = _camera(json.loads((folder / "camera.json").read_text()), "camera.json")
    poses = []
    for json_path in sorted(folder.glob("*.json")):
        if json_path.name == "camera.json":
            continue
        try:
            d = json.loads(json_path.read_text())
        except json.JSONDecodeError as e:
            raise CalibrationError(f"{json_path}: not valid JSON ({e})") from None
        pose = _first(d, ("O_T_EE", "X_BaseHand", "robot_pose"))
        if pose is None:
            continue
        image = d.get("image")
        image_path = folder / image if image else next(
            (json_path.with_suffix(s) for s in IMAGE_SUFFIXES if json_path.with_suffix(s).is_file()), None)
        if image_path is None or not image_path.is_file():
            raise CalibrationError(f"{json_path}: no image beside it (expected {json_path.stem}.png or .jpg)")
        K, D = _camera(d, json_path.name)
        poses.append(CapturedPose(name=json_path.stem, image_path=image_path,
                                  X_BaseHand=parse_pose_matrix(pose, json_path.name),
                                  camera_matrix=K if K is not None else shared_K,
                                  dist_coeffs=D if D is not None else shared_D,
                                  depth_path=folder / d["depth"] if d.get("depth") else None))
    if not poses:
        raise CalibrationError(f"{folder} holds no pose JSON with an O_T_EE beside an image; see "
                               "docs/calibration.md for the layout")
    board = load_dataclass(BoardConfig, meta["board"], where="capture.yaml.board") if "board" in meta else None
    return CaptureDir(poses=tuple(poses), board=board, mode=meta.get("mode"),
                      camera_serial=str(meta.get("camera_serial", "")))


class CaptureWriter:
    """Saves each capture in the layout above so a run can be re-solved with --from-dir."""

    def __init__(self, folder: str | Path, board: BoardConfig, mode: str, camera_serial: str):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        meta = {"format": CAPTURE_FORMAT, "board": to_plain(board), "mode": mode, "camera_serial": camera_serial,
                "date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")}
        atomic_write_text(self.folder / "capture.yaml", yaml.safe_dump(meta, sort_keys=False), fsync=False)
        self.count = 0

    def add(self, rgb: np.ndarray, X_BaseHand: np.ndarray, intrinsics: CameraIntrinsics,
            joint_positions: np.ndarray | None = None, depth_m: np.ndarray | None = None) -> str:
        import cv2

        name = f"pose_{self.count:03d}"
        ok, png = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        if not ok:
            raise ConfigError("could not encode the capture as PNG")
        atomic_write_bytes(self.folder / f"{name}.png", png.tobytes(), fsync=False)
        record = {"O_T_EE": np.asarray(X_BaseHand).reshape(-1).tolist(), "O_T_EE_layout": "row_major",
                  "camera_matrix": intrinsics.matrix.tolist(), "dist_coeffs": list(intrinsics.distortion),
                  "image_size": [intrinsics.width_px, intrinsics.height_px], "image": f"{name}.png"}
        if joint_positions is not None:
            record["joint_positions"] = np.asarray(joint_positions).tolist()
        if depth_m is not None:
            depth_mm = np.clip(np.nan_to_num(depth_m, posinf=0.0) * 1000.0, 0, 65535).round().astype(np.uint16)
            ok, png16 = cv2.imencode(".png", depth_mm)
            atomic_write_bytes(self.folder / f"{name}_depth.png", png16.tobytes(), fsync=False)
            record["depth"] = f"{name}_depth.png"  # uint16 millimetres, registered to the image, 0 = invalid
        atomic_write_text(self.folder / f"{name}.json", json.dumps(record, indent=1), fsync=False)
        self.count += 1
        return name

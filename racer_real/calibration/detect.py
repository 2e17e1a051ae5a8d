"""Find the board in one image and its pose in the camera frame (with the camera's own intrinsics).

A pose that cannot be trusted is returned with `ok = False` and a `reason` a person can act on;
the caller skips it and says so.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from racer_real.calibration.board import BoardConfig
from racer_real.contracts import CameraIntrinsics


@dataclasses.dataclass(frozen=True, kw_only=True)
class DetectorConfig:
    """Thresholds for accepting one view of the board."""

    min_corners: int = 6  # fewest matched points for a pose (ChArUco corners, chessboard corners, tag corners)
    max_reprojection_px: float = 1.5  # PnP reprojection RMS above this marks a bad detection
    max_view_angle_deg: float = 70.0  # board normal vs line of sight; beyond it corners are unreliable
    upscale_small: bool = True  # retry on a 2x upscaled image when markers are small

    def __post_init__(self):
        if self.min_corners < 4:
            raise ValueError(f"min_corners must be >= 4 for a pose, got {self.min_corners}")
        if self.max_reprojection_px <= 0:
            raise ValueError("max_reprojection_px must be positive")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Detection:
    """One view: matched 2D/3D points and the board's pose in the camera frame."""

    ok: bool
    reason: str = ""  # why the view was rejected (empty when ok)
    object_points: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))  # (N, 3) board frame, m
    image_points: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 2)))  # (N, 2) pixels
    X_CameraBoard: np.ndarray | None = None  # (4, 4)
    reprojection_rms_px: float = float("nan")

    @property
    def num_points(self) -> int:
        return len(self.object_points)


def _gray(image: np.ndarray) -> np.ndarray:
    if image.ndim == 3:
        return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    return image


class BoardDetector:
    """Detects one `BoardConfig` target; build once, call `detect` per image."""

    def __init__(self, board: BoardConfig, config: DetectorConfig | None = None):
        self.board = board
        self.config = config or DetectorConfig()
        self._cv_board = board.cv_board()
        params = cv2.aruco.DetectorParameters()
        if board.kind == "apriltag":
            params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_APRILTAG
        else:
            params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        if board.kind == "charuco":
            charuco_params = cv2.aruco.CharucoParameters()
            charuco_params.tryRefineMarkers = True
            self._detector = cv2.aruco.CharucoDetector(self._cv_board, charuco_params, params)
        elif board.kind == "apriltag":
            self._detector = cv2.aruco.ArucoDetector(self._cv_board.getDictionary(), params)
        else:
            self._detector = None

    def _raw_points(self, gray: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None, str]:
        """Matched (object, image) points in this image (+ ChArUco corner ids), or a reason."""
        ids = None
        if self.board.kind == "charuco":
            corners, ids, marker_corners, marker_ids = self._detector.detectBoard(gray)
            if marker_ids is None or len(marker_ids) == 0:
                return None, None, None, "board not seen (no markers found)"
            if ids is None or len(ids) == 0:
                return None, None, None, f"{len(marker_ids)} markers but no ChArUco corners (board mostly hidden or blurred)"
            obj, img = self._cv_board.matchImagePoints(corners, ids)
        elif self.board.kind == "apriltag":
            marker_corners, marker_ids, _ = self._detector.detectMarkers(gray)
            if marker_ids is None or len(marker_ids) == 0:
                return None, None, None, "board not seen (no tags found)"
            obj, img = self._cv_board.matchImagePoints(marker_corners, marker_ids)
        else:
            pattern = (self.board.squares_x - 1, self.board.squares_y - 1)
            found, corners = cv2.findChessboardCornersSB(gray, pattern, cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY)
            if not found:
                return None, None, None, "chessboard not found (it must be fully visible)"
            img = corners.reshape(-1, 2)
            img = self._orient_chessboard(gray, img, pattern)
            obj = self.board.chessboard_corners()
        if obj is None or len(obj) == 0:
            return None, None, None, "no detected point belongs to this board (wrong dictionary or ids?)"
        return np.asarray(obj, dtype=float).reshape(-1, 3), np.asarray(img, dtype=float).reshape(-1, 2), ids, ""

    @staticmethod
    def _orient_chessboard(gray: np.ndarray, img: np.ndarray, pattern: tuple[int, int]) -> np.ndarray:
        # The board's outer corner square is black; the square diagonal inward from corner 0
        # has the same colour. With one odd and one even count a 180-degree turn makes it white.
        cols = pattern[0]
        p0, p1, pc = img[0], img[1], img[cols]
        inside = p0 + 0.5 * (p1 - p0) + 0.5 * (pc - p0)
        across = p0 + 0.5 * (p1 - p0) - 0.5 * (pc - p0)
        sample = lambda p: float(gray[int(np.clip(round(p[1]), 0, gray.shape[0] - 1)),
                                      int(np.clip(round(p[0]), 0, gray.shape[1] - 1))])
        if sample(inside) > sample(across):
            return img[::-1].copy()
        return img

    def detect(self, image: np.ndarray, intrinsics: CameraIntrinsics) -> Detection:
        gray = _gray(image)
        obj, img, ids, reason = self._raw_points(gray)
        too_few = obj is None or len(obj) < self.config.min_corners
        if too_few and self.config.upscale_small and self.board.kind != "chessboard":
            big = cv2.resize(gray, None, fx=2, fy=2, interpolation=cv2.INTER_CUBIC)
            obj2, img2, ids2, _ = self._raw_points(big)
            if obj2 is not None and (obj is None or len(obj2) > len(obj)):
                # Pixel centres of the 2x image back to the original's.
                obj, img, ids = obj2, (img2 + 0.5) / 2 - 0.5, ids2
        if obj is None:
            return Detection(ok=False, reason=reason)
        if len(obj) < self.config.min_corners:
            return Detection(ok=False, reason=f"only {len(obj)} board points seen (need {self.config.min_corners})",
                             object_points=obj, image_points=img)
        if ids is not None and self._cv_board.checkCharucoCornersCollinear(ids):
            return Detection(ok=False, reason="the seen ChArUco corners are collinear (pose undefined)",
                             object_points=obj, image_points=img)
        return self._pose(obj, img, intrinsics)

    def _pose(self, obj: np.ndarray, img: np.ndarray, intrinsics: CameraIntrinsics) -> Detection:
        K = intrinsics.matrix
        dist = np.asarray(intrinsics.distortion, dtype=float)
        ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_IPPE)
        if not ok:
            return Detection(ok=False, reason="solvePnP failed", object_points=obj, image_points=img)
        rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec)
        projected, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
        rms = float(np.sqrt(np.mean(np.sum((projected.reshape(-1, 2) - img) ** 2, axis=1))))
        X = np.eye(4)
        X[:3, :3] = cv2.Rodrigues(rvec)[0]
        X[:3, 3] = tvec.ravel()
        common = dict(object_points=obj, image_points=img, X_CameraBoard=X, reprojection_rms_px=rms)
        if X[2, 3] <= 0:
            return Detection(ok=False, reason="board pose behind the camera (bad detection)", **common)
        if rms > self.config.max_reprojection_px:
            return Detection(ok=False, reason=f"reprojection RMS {rms:.2f} px > {self.config.max_reprojection_px} px "
                             "(blur, glare, or a board config that does not match the print)", **common)
        centre = X[:3, :3] @ self.board.center_m + X[:3, 3]
        cos_view = abs(X[:3, 2] @ centre) / np.linalg.norm(centre)
        angle = float(np.degrees(np.arccos(np.clip(cos_view, -1, 1))))
        if angle > self.config.max_view_angle_deg:
            return Detection(ok=False, reason=f"board seen at {angle:.0f} deg from head-on "
                             f"(> {self.config.max_view_angle_deg:g})", **common)
        return Detection(ok=True, **common)

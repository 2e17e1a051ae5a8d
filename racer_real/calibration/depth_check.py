"""An independent check from depth: the board plane in the point cloud vs the solved board pose.

The colour-based solution predicts where the board is in every view (Y @ M_i @ Z); the camera's
depth sees the same plate. Their disagreement (offset along the normal, angle between normals)
exposes what reprojection cannot: a depth scale error, colour/depth misregistration, or a board
that sags on its mount. It is a warning, not a gate, because depth has biases of its own.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from racer_real.calibration.board import BoardConfig
from racer_real.contracts import CameraIntrinsics

WARN_OFFSET_MM = 8.0  # larger median offsets than this are reported as a warning
WARN_ANGLE_DEG = 3.0


@dataclasses.dataclass(frozen=True, kw_only=True)
class PlaneCheck:
    offset_mm: float  # median signed distance of depth points from the predicted plane (+ = behind it)
    angle_deg: float  # between the fitted depth plane's normal and the predicted one
    num_points: int


def board_plane_check(depth_m: np.ndarray, intrinsics: CameraIntrinsics, X_CameraBoard: np.ndarray,
                      board: BoardConfig, inset_m: float = 0.01) -> PlaneCheck | None:
    """Compare the depth inside the board's predicted outline with the predicted plane (None if too few points)."""
    w, h = board.size_m
    outline = np.array([[inset_m, inset_m, 0], [w - inset_m, inset_m, 0], [w - inset_m, h - inset_m, 0],
                        [inset_m, h - inset_m, 0]])
    rvec = cv2.Rodrigues(X_CameraBoard[:3, :3])[0]
    px, _ = cv2.projectPoints(outline, rvec, X_CameraBoard[:3, 3], intrinsics.matrix,
                              np.asarray(intrinsics.distortion, dtype=float))
    mask = np.zeros(depth_m.shape, np.uint8)
    cv2.fillConvexPoly(mask, np.round(px.reshape(-1, 2)).astype(np.int32), 1)
    v, u = np.nonzero((mask > 0) & (depth_m > 0))
    if len(u) < 50:
        return None
    z = depth_m[v, u].astype(float)
    points = np.stack([(u - intrinsics.cx) / intrinsics.fx * z, (v - intrinsics.cy) / intrinsics.fy * z, z], axis=1)
    normal = X_CameraBoard[:3, 2]  # board +Z, into the print
    signed = (points - X_CameraBoard[:3, 3]) @ normal  # (N,) metres
    keep = np.abs(signed - np.median(signed)) < 0.02  # drop the hand or background seen through gaps
    points = points[keep]
    centred = points - points.mean(axis=0)
    fitted = np.linalg.svd(centred, full_matrices=False)[2][2]
    angle = float(np.degrees(np.arccos(np.clip(abs(fitted @ normal), -1.0, 1.0))))
    return PlaneCheck(offset_mm=float(np.median(signed[keep]) * 1e3), angle_deg=angle, num_points=int(keep.sum()))

"""Synthetic views of a board through a pinhole camera (tests, benchmarks, `--from-dir` demos).

The printed face is warped into the camera with the homography of the board plane, rendered
at `supersample`x and area-averaged down so edges blur like a real lens, then noised.
"""

from __future__ import annotations

import cv2
import numpy as np

from racer_real.calibration.board import BoardConfig
from racer_real.contracts import CameraIntrinsics


def render_view(board: BoardConfig, intrinsics: CameraIntrinsics, X_CameraBoard: np.ndarray,
                rng: np.random.Generator | None = None, noise_std: float = 2.0, supersample: int = 3,
                background: int = 110) -> np.ndarray:
    """(H, W, 3) uint8 image of the board at pose `X_CameraBoard` (zero distortion)."""
    ppm = 4000.0  # texture pixels per metre: 0.25 mm texels, finer than any camera pixel here
    texture = board.render(ppm, with_margin=True)
    margin = round(board.margin_m * ppm)
    # texture pixel (u, v) centre <-> board point ((u - margin + 0.5) / ppm, (v - margin + 0.5) / ppm)
    H_board_tex = np.array([[1 / ppm, 0, (0.5 - margin) / ppm], [0, 1 / ppm, (0.5 - margin) / ppm], [0, 0, 1]])
    s = supersample
    K = intrinsics.matrix.copy()
    K[:2] *= s
    K[0, 2] = (intrinsics.cx + 0.5) * s - 0.5  # keep pixel centres aligned when downsampling
    K[1, 2] = (intrinsics.cy + 0.5) * s - 0.5
    R, t = X_CameraBoard[:3, :3], X_CameraBoard[:3, 3]
    H_cam_board = K @ np.column_stack([R[:, 0], R[:, 1], t])
    H = H_cam_board @ H_board_tex
    size = (intrinsics.width_px * s, intrinsics.height_px * s)
    big = cv2.warpPerspective(texture, H, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                              borderValue=-1)
    mask = cv2.warpPerspective(np.full_like(texture, 255), H, size, flags=cv2.INTER_NEAREST)
    big = np.where(mask > 0, big, background).astype(np.float32)
    image = cv2.resize(big, (intrinsics.width_px, intrinsics.height_px), interpolation=cv2.INTER_AREA)
    if rng is not None and noise_std > 0:
        image = image + rng.normal(0.0, noise_std, image.shape)
    image = np.clip(np.round(image), 0, 255).astype(np.uint8)
    return np.repeat(image[:, :, None], 3, axis=2)


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = np.array([0, 0, 1.0])) -> np.ndarray:
    """Camera pose (OpenCV axes: +Z forward, +Y down) at `eye` looking at `target`."""
    z = np.asarray(target, float) - np.asarray(eye, float)
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    X = np.eye(4)
    X[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    X[:3, 3] = eye
    return X


def perturb(X: np.ndarray, rng: np.random.Generator, translation_std_m: float, rotation_std_deg: float) -> np.ndarray:
    """X with small random translation and rotation noise (robot pose repeatability)."""
    from scipy.spatial.transform import Rotation

    out = X.copy()
    out[:3, :3] = X[:3, :3] @ Rotation.from_rotvec(np.radians(rotation_std_deg) * rng.normal(size=3)).as_matrix()
    out[:3, 3] = X[:3, 3] + translation_std_m * rng.normal(size=3)
    return out


def synthetic_views(board: BoardConfig, intrinsics: CameraIntrinsics, Y: np.ndarray, Z: np.ndarray,
                    rng: np.random.Generator, n: int | None = None, mode: str = "eye_to_hand",
                    robot_noise: tuple[float, float] = (1e-4, 0.01), printed: BoardConfig | None = None,
                    X_CameraBoard_list: list[np.ndarray] | None = None, noise_std: float = 2.0):
    """Views of a known set-up (see solve.py: X_CameraBoard = Y @ M @ Z) for tests and demos.

    `printed` renders a different board than `board` (a print that does not match its YAML);
    `robot_noise` is (metres, degrees) of repeatability noise on the reported hand poses.
    """
    from racer_real.calibration.pipeline import View
    from racer_real.calibration.poses import PosePlanConfig, sample_board_views
    from racer_real.calibration.solve import invert

    if X_CameraBoard_list is None:
        X_CameraBoard_list = sample_board_views(board, intrinsics, PosePlanConfig(), rng, n)
    views = []
    for i, T in enumerate(X_CameraBoard_list):
        M = invert(Y) @ T @ invert(Z)
        X_BaseHand = M if mode == "eye_to_hand" else invert(M)
        image = render_view(printed or board, intrinsics, T, rng, noise_std=noise_std)
        views.append(View(name=f"pose_{i:03d}", rgb=image, X_BaseHand=perturb(X_BaseHand, rng, *robot_noise)))
    return views

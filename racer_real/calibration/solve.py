"""Hand-eye solvers: every OpenCV method, scored, the best refined on reprojection.

One form covers both set-ups. For each pose i the board seen by the camera satisfies

    X_CameraBoard_i = Y @ M_i @ Z

- eye-to-hand (static camera, board on the hand): M_i = X_BaseHand_i, Y = X_CameraBase,
  Z = X_HandBoard; the answer is X_BaseCamera = inv(Y).
- eye-in-hand (camera on the hand, board fixed in the world): M_i = X_HandBase_i = inv(X_BaseHand_i),
  Y = X_CameraHand, Z = X_BaseBoard; the answer is X_HandCamera = inv(Y).

"Hand" is whatever frame the robot reports (libfranka's O_T_EE, or the flange); Z absorbs it.
"""

from __future__ import annotations

import dataclasses
import logging

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from racer_real.contracts import CameraIntrinsics, rotation_between_deg
from racer_real.errors import CalibrationError

logger = logging.getLogger(__name__)

MODES = ("eye_to_hand", "eye_in_hand")
HAND_EYE_METHODS = {
    "tsai": cv2.CALIB_HAND_EYE_TSAI, "park": cv2.CALIB_HAND_EYE_PARK, "horaud": cv2.CALIB_HAND_EYE_HORAUD,
    "andreff": cv2.CALIB_HAND_EYE_ANDREFF, "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS,
}
ROBOT_WORLD_METHODS = {"shah": cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH, "li": cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI}
METHODS = tuple(HAND_EYE_METHODS) + tuple(ROBOT_WORLD_METHODS)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SolverConfig:
    """What counts as a usable, well-conditioned and trustworthy calibration."""

    mode: str = "eye_to_hand"  # one of MODES
    min_poses: int = 3  # OpenCV's minimum; fewer is an error
    recommended_poses: int = 10  # fewer gives a warning
    min_rotation_deg: float = 10.0  # largest relative rotation between two poses must exceed this
    degenerate_axis_ratio: float = 0.01  # 2nd/1st eigenvalue of the rotation-axis scatter below this: error
    weak_axis_ratio: float = 0.05  # ... below this: warning
    max_reprojection_px: float = 2.0  # final RMS above this: refuse to write a calibration
    max_translation_spread_mm: float = 10.0  # board-in-hand consistency (PnP per pose vs solution) limits
    max_rotation_spread_deg: float = 2.0
    max_scale_error: float = 0.005  # fitted board scale off 1 by more than this: the print does not match the YAML
    refine: bool = True  # nonlinear least squares on reprojection after the best closed-form method

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        if self.min_poses < 3:
            raise ValueError("hand-eye calibration needs min_poses >= 3")


@dataclasses.dataclass(frozen=True, kw_only=True)
class PoseData:
    """One usable view: the robot's pose, the board's pose from PnP, and its matched points."""

    X_BaseHand: np.ndarray  # (4, 4) as reported by the robot
    X_CameraBoard: np.ndarray  # (4, 4) from detection
    object_points: np.ndarray  # (N, 3) board frame
    image_points: np.ndarray  # (N, 2) pixels
    name: str = ""


@dataclasses.dataclass(frozen=True, kw_only=True)
class MethodResult:
    method: str
    Y: np.ndarray  # see the module docstring
    Z: np.ndarray
    translation_spread_mm: float  # RMS of per-pose board-in-hand (eye-to-hand) translations about their mean
    rotation_spread_deg: float
    reprojection_rms_px: float
    per_pose_px: np.ndarray  # (P,)
    error: str = ""  # set when OpenCV failed or returned nonsense

    @property
    def X_answer(self) -> np.ndarray:
        """X_BaseCamera (eye-to-hand) or X_HandCamera (eye-in-hand)."""
        return invert(self.Y)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Solution:
    best: MethodResult  # the refined (or best closed-form) result
    methods: tuple[MethodResult, ...]  # every closed-form method, in METHODS order
    board_scale: float  # fitted scale of the printed board (1 = matches the YAML)
    uncertainty_mm: float  # 1-sigma camera position from the refinement's covariance
    uncertainty_deg: float
    warnings: tuple[str, ...]


def invert(X: np.ndarray) -> np.ndarray:
    Xi = np.eye(4)
    Xi[:3, :3] = X[:3, :3].T
    Xi[:3, 3] = -X[:3, :3].T @ X[:3, 3]
    return Xi


def _make(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    X = np.eye(4)
    X[:3, :3] = R
    X[:3, 3] = np.asarray(t).ravel()
    return X


def pose_error(X_a: np.ndarray, X_b: np.ndarray) -> tuple[float, float]:
    """(translation mm, rotation deg) between two poses."""
    return (float(np.linalg.norm(X_a[:3, 3] - X_b[:3, 3]) * 1e3), rotation_between_deg(X_a[:3, :3], X_b[:3, :3]))


def robot_motions(poses: list[PoseData], mode: str) -> list[np.ndarray]:
    return [p.X_BaseHand if mode == "eye_to_hand" else invert(p.X_BaseHand) for p in poses]


def check_motion(poses: list[PoseData], config: SolverConfig) -> list[str]:
    """Raise on too few poses or degenerate rotations; return warnings for weak ones."""
    warnings = []
    if len(poses) < config.min_poses:
        raise CalibrationError(f"only {len(poses)} usable poses (need at least {config.min_poses}); "
                               "make the board visible in more poses or capture more")
    if len(poses) < config.recommended_poses:
        warnings.append(f"only {len(poses)} usable poses; {config.recommended_poses}+ give a reliable result")
    axes, angles = [], []
    for i in range(len(poses)):
        for j in range(i + 1, len(poses)):
            R = poses[i].X_BaseHand[:3, :3].T @ poses[j].X_BaseHand[:3, :3]
            rotvec = Rotation.from_matrix(R).as_rotvec()
            angle = np.linalg.norm(rotvec)
            angles.append(angle)
            if angle > np.radians(2.0):
                axes.append(rotvec / angle * np.sin(min(angle, np.pi / 2)))
    max_angle = np.degrees(max(angles))
    if max_angle < config.min_rotation_deg:
        raise CalibrationError(f"degenerate motion: the hand rotates at most {max_angle:.1f} deg between poses "
                               f"(need > {config.min_rotation_deg:g}); tilt the board about several axes")
    scatter = np.einsum("ni,nj->ij", np.array(axes), np.array(axes))
    eig = np.sort(np.linalg.eigvalsh(scatter))[::-1]
    ratio = eig[1] / eig[0]
    if ratio < config.degenerate_axis_ratio:
        axis = np.linalg.eigh(scatter)[1][:, -1]
        raise CalibrationError(f"degenerate motion: all rotations are about one axis (hand frame axis "
                               f"{np.round(axis, 2).tolist()}), so the calibration along it is undetermined; "
                               "add poses that rotate about two other axes")
    if ratio < config.weak_axis_ratio:
        warnings.append(f"weak motion: rotations are mostly about one axis (axis ratio {ratio:.3f}); "
                        "add poses with rotations about other axes")
    return warnings


def _mean_pose(Xs: list[np.ndarray]) -> np.ndarray:
    R_sum = sum(X[:3, :3] for X in Xs)
    U, _, Vt = np.linalg.svd(R_sum)
    R = U @ np.diag([1, 1, np.linalg.det(U @ Vt)]) @ Vt
    return _make(R, np.mean([X[:3, 3] for X in Xs], axis=0))


def project(poses: list[PoseData], motions: list[np.ndarray], Y: np.ndarray, Z: np.ndarray,
            intrinsics: CameraIntrinsics, scale: float = 1.0) -> list[np.ndarray]:
    """Board points of every pose projected through Y @ M_i @ Z."""
    K, dist = intrinsics.matrix, np.asarray(intrinsics.distortion, dtype=float)
    out = []
    for p, M in zip(poses, motions):
        X = Y @ M @ Z
        rvec = cv2.Rodrigues(X[:3, :3])[0]
        pts, _ = cv2.projectPoints(p.object_points * scale, rvec, X[:3, 3], K, dist)
        out.append(pts.reshape(-1, 2))
    return out


def score(method: str, Y: np.ndarray, poses: list[PoseData], motions: list[np.ndarray],
          intrinsics: CameraIntrinsics, Z: np.ndarray | None = None) -> MethodResult:
    Yi = invert(Y)
    Z_each = [invert(M) @ Yi @ p.X_CameraBoard for p, M in zip(poses, motions)]
    if Z is None:
        Z = _mean_pose(Z_each)
    spread = [pose_error(Zi, Z) for Zi in Z_each]
    projected = project(poses, motions, Y, Z, intrinsics)
    per_pose = np.array([np.sqrt(np.mean(np.sum((q - p.image_points) ** 2, axis=1)))
                         for q, p in zip(projected, poses)])
    all_sq = np.concatenate([np.sum((q - p.image_points) ** 2, axis=1) for q, p in zip(projected, poses)])
    return MethodResult(method=method, Y=Y, Z=Z,
                        translation_spread_mm=float(np.sqrt(np.mean([s[0] ** 2 for s in spread]))),
                        rotation_spread_deg=float(np.sqrt(np.mean([s[1] ** 2 for s in spread]))),
                        reprojection_rms_px=float(np.sqrt(np.mean(all_sq))), per_pose_px=per_pose)


def _failed(method: str, message: str) -> MethodResult:
    nan = float("nan")
    return MethodResult(method=method, Y=np.full((4, 4), np.nan), Z=np.full((4, 4), np.nan),
                        translation_spread_mm=nan, rotation_spread_deg=nan, reprojection_rms_px=nan,
                        per_pose_px=np.zeros(0), error=message)


def _col(X: np.ndarray) -> np.ndarray:
    return X[:3, 3].reshape(3, 1).copy()  # OpenCV wants (3, 1) translations here


def closed_form(method: str, poses: list[PoseData], motions: list[np.ndarray],
                intrinsics: CameraIntrinsics) -> MethodResult:
    """One OpenCV method, scored on the data."""
    T = [p.X_CameraBoard for p in poses]
    try:
        if method in HAND_EYE_METHODS:
            hand2base = [invert(M) for M in motions]
            R, t = cv2.calibrateHandEye([X[:3, :3] for X in hand2base], [_col(X) for X in hand2base],
                                        [X[:3, :3] for X in T], [_col(X) for X in T],
                                        method=HAND_EYE_METHODS[method])
            Y = invert(_make(R, t))
            result = score(method, Y, poses, motions, intrinsics)
        else:
            R_z, t_z, R_y, t_y = cv2.calibrateRobotWorldHandEye(
                [X[:3, :3] for X in T], [_col(X) for X in T],
                [M[:3, :3] for M in motions], [_col(M) for M in motions], method=ROBOT_WORLD_METHODS[method])
            result = score(method, _make(R_y, t_y), poses, motions, intrinsics, Z=invert(_make(R_z, t_z)))
    except cv2.error as e:
        return _failed(method, f"OpenCV failed: {e.err}")
    if not np.all(np.isfinite(result.Y)) or not np.isfinite(result.reprojection_rms_px):
        return _failed(method, "returned a non-finite pose")
    return result


def _to_vec(X: np.ndarray) -> np.ndarray:
    return np.concatenate([Rotation.from_matrix(X[:3, :3]).as_rotvec(), X[:3, 3]])


def _from_vec(v: np.ndarray) -> np.ndarray:
    return _make(Rotation.from_rotvec(v[:3]).as_matrix(), v[3:6])


def refine(start: MethodResult, poses: list[PoseData], motions: list[np.ndarray], intrinsics: CameraIntrinsics,
           fit_scale: bool) -> tuple[MethodResult, float, np.ndarray]:
    """Least squares on every corner's reprojection; returns (result, board scale, covariance of Y's 6 params)."""
    def residuals(v):
        s = v[12] if fit_scale else 1.0
        projected = project(poses, motions, _from_vec(v[:6]), _from_vec(v[6:12]), intrinsics, s)
        return np.concatenate([(q - p.image_points).ravel() for q, p in zip(projected, poses)])

    v0 = np.concatenate([_to_vec(start.Y), _to_vec(start.Z)] + ([[1.0]] if fit_scale else []))
    fit = least_squares(residuals, v0, loss="huber", f_scale=1.0, x_scale="jac", method="trf")
    Y, Z = _from_vec(fit.x[:6]), _from_vec(fit.x[6:12])
    J = fit.jac
    dof = max(len(fit.fun) - len(fit.x), 1)
    sigma2 = float(np.sum(fit.fun ** 2) / dof)
    cov = np.linalg.pinv(J.T @ J) * sigma2
    name = f"{start.method}+refined"
    return score(name, Y, poses, motions, intrinsics, Z=Z), (float(fit.x[12]) if fit_scale else 1.0), cov[:6, :6]


def _answer_uncertainty(Y: np.ndarray, cov_Y: np.ndarray) -> tuple[float, float]:
    """1-sigma position (mm) and rotation (deg) of inv(Y), by first-order propagation."""
    v = _to_vec(Y)
    eps = 1e-6
    J = np.zeros((6, 6))
    base = _to_vec(invert(Y))
    for k in range(6):
        dv = v.copy()
        dv[k] += eps
        J[:, k] = (_to_vec(invert(_from_vec(dv))) - base) / eps
    cov = J @ cov_Y @ J.T
    return float(np.sqrt(np.trace(cov[3:, 3:])) * 1e3), float(np.degrees(np.sqrt(np.trace(cov[:3, :3]))))


def solve(poses: list[PoseData], intrinsics: CameraIntrinsics, config: SolverConfig | None = None,
          board_square_m: float | None = None, check: bool = True) -> Solution:
    """Every method, pick the lowest reprojection RMS, refine, then (when `check`) make sure it can
    be trusted: raise `CalibrationError` rather than return a bad calibration."""
    config = config or SolverConfig()
    warnings = check_motion(poses, config)
    motions = robot_motions(poses, config.mode)
    results = tuple(closed_form(m, poses, motions, intrinsics) for m in METHODS)
    usable = [r for r in results if not r.error]
    for r in results:
        if r.error:
            logger.warning("%s: %s", r.method, r.error)
    if not usable:
        raise CalibrationError("every hand-eye method failed; check that robot poses and images belong together")
    best = min(usable, key=lambda r: r.reprojection_rms_px)
    scale, unc_mm, unc_deg = 1.0, float("nan"), float("nan")
    if config.refine:
        # A free board scale first: a print that does not match the YAML shows up here, not as a silent offset.
        _, scale, _ = refine(best, poses, motions, intrinsics, fit_scale=True)
        best, _, cov = refine(best, poses, motions, intrinsics, fit_scale=False)
        unc_mm, unc_deg = _answer_uncertainty(best.Y, cov)
    solution = Solution(best=best, methods=results, board_scale=scale, uncertainty_mm=unc_mm,
                        uncertainty_deg=unc_deg, warnings=tuple(warnings))
    if check:
        check_trust(solution, config, board_square_m)
    return solution


def check_trust(solution: Solution, config: SolverConfig, board_square_m: float | None = None) -> None:
    """Raise `CalibrationError` naming every reason the solution cannot be trusted."""
    scale, best = solution.board_scale, solution.best
    if abs(scale - 1.0) > config.max_scale_error:
        hint = (f"; measured square ≈ {scale * board_square_m * 1e3:.2f} mm" if board_square_m else "")
        raise CalibrationError(f"the board looks {scale * 100:.1f}% of its configured size{hint}: the print does "
                               "not match the board YAML. Measure the printed squares and markers and fix "
                               "square_length_m / marker_length_m (or reprint at 100% scale)")
    problems = []
    if best.reprojection_rms_px > config.max_reprojection_px:
        problems.append(f"reprojection RMS {best.reprojection_rms_px:.2f} px > {config.max_reprojection_px:g} px")
    if best.translation_spread_mm > config.max_translation_spread_mm:
        problems.append(f"board-in-hand spread {best.translation_spread_mm:.1f} mm > {config.max_translation_spread_mm:g} mm")
    if best.rotation_spread_deg > config.max_rotation_spread_deg:
        problems.append(f"board-in-hand spread {best.rotation_spread_deg:.2f} deg > {config.max_rotation_spread_deg:g} deg")
    if problems:
        raise CalibrationError("calibration is not trustworthy: " + "; ".join(problems) +
                               ". Check that the board is rigidly mounted, the robot poses match the images "
                               "(timestamps, O_T_EE vs flange), the mode is right, and the intrinsics are the camera's own")

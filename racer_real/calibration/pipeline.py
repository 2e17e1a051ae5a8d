"""Images + robot poses -> detections -> solution, with every skipped pose and its reason."""

from __future__ import annotations

import dataclasses
import logging
from typing import Iterable

import numpy as np

from racer_real.calibration.board import BoardConfig
from racer_real.calibration.depth_check import WARN_ANGLE_DEG, WARN_OFFSET_MM, PlaneCheck, board_plane_check
from racer_real.calibration.detect import BoardDetector, Detection, DetectorConfig
from racer_real.calibration.solve import PoseData, Solution, SolverConfig, check_trust, solve
from racer_real.contracts import CameraIntrinsics
from racer_real.errors import CalibrationError

logger = logging.getLogger(__name__)

OUTLIER_FACTOR = 3.0  # a pose whose reprojection RMS exceeds this many times the median is dropped
OUTLIER_MIN_PX = 1.0  # ... and exceeds this


@dataclasses.dataclass(frozen=True, kw_only=True)
class View:
    """One capture: the image and the robot's pose when it was taken."""

    name: str
    rgb: np.ndarray  # (H, W, 3) uint8
    X_BaseHand: np.ndarray  # (4, 4)
    depth_m: np.ndarray | None = None  # (H, W) float32 metres registered to rgb, 0 = invalid (optional)


@dataclasses.dataclass(frozen=True, kw_only=True)
class ViewOutcome:
    name: str
    used: bool
    reason: str  # why it was skipped ("" when used)
    detection: Detection


@dataclasses.dataclass(frozen=True, kw_only=True)
class CalibrationOutcome:
    solution: Solution
    poses: tuple[PoseData, ...]  # the poses the solution used
    views: tuple[ViewOutcome, ...]  # every view, used or not
    intrinsics: CameraIntrinsics
    board: BoardConfig
    mode: str
    depth_checks: tuple[tuple[str, PlaneCheck], ...] = ()  # (view name, check) where depth was captured

    @property
    def skipped(self) -> list[ViewOutcome]:
        return [v for v in self.views if not v.used]


def detect_views(views: Iterable[View], board: BoardConfig, intrinsics: CameraIntrinsics,
                 detector_config: DetectorConfig | None = None) -> tuple[list[PoseData], list[ViewOutcome]]:
    detector = BoardDetector(board, detector_config)
    poses, outcomes = [], []
    for view in views:
        if view.rgb.shape[:2] != (intrinsics.height_px, intrinsics.width_px):
            raise CalibrationError(f"{view.name}: image is {view.rgb.shape[1]}x{view.rgb.shape[0]} but the "
                                   f"intrinsics are for {intrinsics.width_px}x{intrinsics.height_px}")
        d = detector.detect(view.rgb, intrinsics)
        outcomes.append(ViewOutcome(name=view.name, used=d.ok, reason=d.reason, detection=d))
        if d.ok:
            poses.append(PoseData(X_BaseHand=view.X_BaseHand, X_CameraBoard=d.X_CameraBoard,
                                  object_points=d.object_points, image_points=d.image_points, name=view.name))
        else:
            logger.info("skipping %s: %s", view.name, d.reason)
    return poses, outcomes


def _no_board_error(board: BoardConfig, outcomes: list[ViewOutcome]) -> CalibrationError:
    reasons = sorted({o.reason for o in outcomes})
    return CalibrationError(
        f"the board was not usable in any of the {len(outcomes)} images ({'; '.join(reasons)}). Check that the "
        f"config matches the printed board ({board.describe()}), that its printed face looks at the camera, and "
        "that the image is in focus")


def calibrate_views(views: Iterable[View], board: BoardConfig, intrinsics: CameraIntrinsics,
                    solver_config: SolverConfig | None = None,
                    detector_config: DetectorConfig | None = None) -> CalibrationOutcome:
    views = list(views)
    solver_config = solver_config or SolverConfig()
    poses, outcomes = detect_views(views, board, intrinsics, detector_config)
    if not outcomes:
        raise CalibrationError("no images to calibrate from")
    if not poses:
        raise _no_board_error(board, outcomes)
    if len(poses) < solver_config.min_poses:
        skipped = "; ".join(f"{o.name}: {o.reason}" for o in outcomes if not o.used)
        raise CalibrationError(f"only {len(poses)} of {len(outcomes)} poses are usable (need at least "
                               f"{solver_config.min_poses}). Skipped: {skipped}")
    square = board.square_length_m if board.kind != "apriltag" else board.marker_length_m
    solution = solve(poses, intrinsics, solver_config, board_square_m=square, check=False)
    per_pose = solution.best.per_pose_px
    limit = max(OUTLIER_FACTOR * float(np.median(per_pose)), OUTLIER_MIN_PX)
    bad = {p.name for p, e in zip(poses, per_pose) if e > limit}
    if bad and len(poses) - len(bad) >= solver_config.min_poses:
        logger.warning("dropping %d outlier poses (reprojection > %.2f px): %s", len(bad), limit, sorted(bad))
        poses = [p for p in poses if p.name not in bad]
        outcomes = [dataclasses.replace(o, used=False, reason=f"outlier after solving (> {limit:.2f} px)")
                    if o.name in bad else o for o in outcomes]
        solution = solve(poses, intrinsics, solver_config, board_square_m=square, check=False)
    check_trust(solution, solver_config, square)
    depth_checks = _depth_checks(views, poses, solution, intrinsics, board, solver_config.mode)
    warnings = list(solution.warnings)
    if depth_checks:
        offset = float(np.median([c.offset_mm for _, c in depth_checks]))
        angle = float(np.median([c.angle_deg for _, c in depth_checks]))
        if abs(offset) > WARN_OFFSET_MM or angle > WARN_ANGLE_DEG:
            warnings.append(f"depth disagrees with the solved board pose: median offset {offset:.1f} mm, "
                            f"normal {angle:.1f} deg; check the depth scale and colour/depth registration")
    solution = dataclasses.replace(solution, warnings=tuple(warnings))
    for w in solution.warnings:
        logger.warning("%s", w)
    return CalibrationOutcome(solution=solution, poses=tuple(poses), views=tuple(outcomes), intrinsics=intrinsics,
                              board=board, mode=solver_config.mode, depth_checks=tuple(depth_checks))


def _depth_checks(views: list[View], poses: list[PoseData], solution: Solution, intrinsics: CameraIntrinsics,
                  board: BoardConfig, mode: str) -> list[tuple[str, PlaneCheck]]:
    from racer_real.calibration.solve import robot_motions

    depth = {v.name: v.depth_m for v in views if v.depth_m is not None}
    checks = []
    for pose, M in zip(poses, robot_motions(poses, mode)):
        if pose.name in depth:
            check = board_plane_check(depth[pose.name], intrinsics, solution.best.Y @ M @ solution.best.Z, board)
            if check is not None:
                checks.append((pose.name, check))
    return checks

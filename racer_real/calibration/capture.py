"""Visit planned poses with any `Arm` + `Camera` (the twin or the real Panda and D455) and capture.

Every capture is saved in the capture-folder layout (store.py) so the run can be re-solved
later with `--from-dir`.
"""

from __future__ import annotations

import logging
from typing import Callable

import numpy as np

from racer_real.calibration.attachment import X_FlangeBoard, BoardMount
from racer_real.calibration.board import BoardConfig
from racer_real.calibration.detect import BoardDetector
from racer_real.calibration.pipeline import View
from racer_real.calibration.poses import X_FLANGE_EE, PlannedPose
from racer_real.calibration.solve import invert
from racer_real.calibration.store import CaptureWriter
from racer_real.contracts import Arm, Camera
from racer_real.errors import CalibrationError, RacerError

logger = logging.getLogger(__name__)


def make_ik(kinematics, q_home: np.ndarray) -> Callable[[np.ndarray], np.ndarray | None]:
    """Flange pose -> joints near home, or None; `kinematics` is the station's `ArmKinematics`."""
    def ik(X_BaseFlange: np.ndarray) -> np.ndarray | None:
        try:
            q = kinematics.ik(X_BaseFlange @ X_FLANGE_EE, q_home)
        except RacerError:
            return None
        # A wrist flipped far from home makes long sweeps between poses: not worth it.
        return q if np.max(np.abs(q - q_home)) < 2.6 else None
    return ik


def order_by_travel(plan: list[PlannedPose], q_start: np.ndarray) -> list[PlannedPose]:
    """Nearest-neighbour tour in joint space (short, gentle moves between captures)."""
    left, tour, q = list(plan), [], np.asarray(q_start, dtype=float)
    while left:
        k = int(np.argmin([np.max(np.abs(p.q - q)) if p.q is not None else 0.0 for p in left]))
        tour.append(left.pop(k))
        q = tour[-1].q if tour[-1].q is not None else q
    return tour


def guess_camera_from_view(arm: Arm, camera: Camera, board: BoardConfig, mount: BoardMount) -> np.ndarray | None:
    """A rough X_BaseCamera from one view of the board at the arm's current pose and the nominal mount."""
    frame = camera.capture()
    detection = BoardDetector(board).detect(frame.rgb, frame.intrinsics)
    if not detection.ok:
        return None
    X_EEBoard = invert(X_FLANGE_EE) @ X_FlangeBoard(board, mount)
    return arm.get_state().X_BaseEE @ X_EEBoard @ invert(detection.X_CameraBoard)


def capture_views(arm: Arm, camera: Camera, plan: list[PlannedPose], writer: CaptureWriter | None,
                  progress: bool = True, discard_frames: int = 0) -> list[View]:
    """Move to each planned pose, capture, record O_T_EE from the measured joints.
    `discard_frames`: frames dropped after each motion (a live camera's queue may hold older ones)."""
    from racer_real.cli import progress_bar

    views = []
    tour = order_by_travel(plan, arm.get_state().joint_positions)
    for planned in progress_bar(tour, desc="capturing", unit="pose", disable=not progress):
        if planned.q is None:
            raise CalibrationError("planned pose has no joint solution; plan with IK")
        try:
            arm.move_to_joints(planned.q)
        except RacerError as e:
            logger.warning("skipping a pose the arm refused: %s", e)
            continue
        for _ in range(discard_frames):
            camera.capture()
        frame = camera.capture()
        state = arm.get_state()
        name = writer.add(frame.rgb, state.X_BaseEE, frame.intrinsics, state.joint_positions, frame.depth_m) \
            if writer else f"pose_{len(views):03d}"
        views.append(View(name=name, rgb=frame.rgb, X_BaseHand=state.X_BaseEE, depth_m=frame.depth_m))
    return views

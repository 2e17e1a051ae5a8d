"""`python -m racer_real.calibrate`: eye-to-hand (or eye-in-hand) extrinsics of the camera.

Sources: `--sim` (the Drake twin, board on the flange), real hardware (`--robot-ip`,
`--camera-serial`), or `--from-dir DIR` (images + robot poses captured before or elsewhere).
`--export-board FILE.pdf|png` writes the target for printing at true scale.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

import numpy as np

from racer_real.calibration.attachment import BoardAttachment, BoardMount, X_FlangeBoard
from racer_real.calibration.board import CALIBRATION_DIR, export_board, load_board
from racer_real.calibration.capture import capture_views, guess_camera_from_view, make_ik
from racer_real.calibration.pipeline import CalibrationOutcome, View, calibrate_views
from racer_real.calibration.poses import PosePlanConfig, plan_poses
from racer_real.calibration.report import method_rows, summary_table, write_overlays, write_residual_plot
from racer_real.calibration.solve import MODES, SolverConfig, pose_error
from racer_real.calibration.store import CaptureWriter, calibration_path, read_capture_dir, write_calibration
from racer_real.config import atomic_write_text
from racer_real.contracts import CameraIntrinsics
from racer_real.errors import CalibrationError, ConfigError, RacerError

logger = logging.getLogger(__name__)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m racer_real.calibrate", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    source = p.add_mutually_exclusive_group()
    source.add_argument("--sim", action="store_true", help="calibrate the Drake twin's D455 (prints the error "
                        "against the ground-truth camera pose)")
    source.add_argument("--from-dir", type=Path, metavar="DIR", help="solve from saved images + O_T_EE JSONs")
    source.add_argument("--export-board", type=Path, metavar="FILE", help="write the board as .pdf or .png at true "
                        "scale and exit")
    p.add_argument("--robot-ip", help="real Panda (franky); with --camera-serial")
    p.add_argument("--camera-serial", help="real RealSense serial (also names the output file)")
    p.add_argument("--board", default="charuco_default", help="board name in calibration/ or a YAML path")
    p.add_argument("--mode", choices=MODES, default=None, help="eye_to_hand (static camera, default) or eye_in_hand")
    p.add_argument("--poses", type=int, default=20, help="number of poses to plan and visit (default 20)")
    p.add_argument("--out", type=Path, help="calibration YAML (default calibration/<serial>.yaml)")
    p.add_argument("--capture-dir", type=Path, help="where captures are saved (default: beside --out)")
    p.add_argument("--report-dir", type=Path, help="overlays + residual plot (default: beside --out)")
    p.add_argument("--no-report", action="store_true", help="skip the PNG report")
    p.add_argument("--scenario", type=Path, help="station scenario YAML for --sim (default station/default.yaml)")
    p.add_argument("--camera-pose", type=float, nargs=6, metavar=("X", "Y", "Z", "ROLL", "PITCH", "YAW"),
                   help="override the scenario camera (metres, degrees, base frame)")
    p.add_argument("--camera-guess", type=float, nargs=6, metavar=("X", "Y", "Z", "ROLL", "PITCH", "YAW"),
                   help="real hardware: rough camera pose for planning when the board is not in view at start")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path, metavar="PATH", help="machine-readable result")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    return p


def _x_from_pose6(pose6) -> np.ndarray:
    from pydrake.math import RigidTransform, RollPitchYaw

    return RigidTransform(RollPitchYaw(np.radians(pose6[3:])), np.array(pose6[:3])).GetAsMatrix4()


def _paths(args, serial: str) -> tuple[Path, Path, Path]:
    out = args.out or calibration_path(serial, CALIBRATION_DIR)
    capture = args.capture_dir or out.with_name(out.stem + "_capture")
    report = args.report_dir or out.with_name(out.stem + "_report")
    return out, capture, report


def _solve_and_write(args, views: list[View], board, intrinsics: CameraIntrinsics, mode: str, serial: str,
                     out: Path, report_dir: Path, X_truth: np.ndarray | None, result: dict) -> CalibrationOutcome:
    outcome = calibrate_views(views, board, intrinsics, SolverConfig(mode=mode))
    best = outcome.solution.best
    residuals = {"translation_mm": best.translation_spread_mm, "rotation_deg": best.rotation_spread_deg,
                 "reprojection_px": best.reprojection_rms_px}
    uncertainty = {"translation_mm": outcome.solution.uncertainty_mm, "rotation_deg": outcome.solution.uncertainty_deg}
    if outcome.depth_checks:
        checks = [c for _, c in outcome.depth_checks]
        result["depth_check"] = {"views": len(checks),
                                 "median_offset_mm": float(np.median([c.offset_mm for c in checks])),
                                 "median_angle_deg": float(np.median([c.angle_deg for c in checks]))}
    extra = {"board": board.describe(), "board_scale": round(outcome.solution.board_scale, 6),
             "skipped_poses": len(outcome.skipped), "warnings": list(outcome.solution.warnings)}
    if "depth_check" in result:
        extra["depth_check"] = {k: round(v, 4) for k, v in result["depth_check"].items()}
    if X_truth is not None:
        t_err, r_err = pose_error(best.X_answer, X_truth)
        result.update(translation_error_mm=t_err, rotation_error_deg=r_err)
        extra["sim_error"] = {"translation_mm": round(t_err, 4), "rotation_deg": round(r_err, 5)}
    write_calibration(out, camera_serial=serial, mode=mode, X=best.X_answer, intrinsics=intrinsics,
                      method=best.method, residuals=residuals, uncertainty=uncertainty,
                      num_poses=len(outcome.poses), extra=extra)
    key = "X_BaseCamera" if mode == "eye_to_hand" else "X_HandCamera"
    result.update({key: best.X_answer.tolist(), "method": best.method, "residuals": residuals,
                   "uncertainty": uncertainty, "poses_used": len(outcome.poses), "out": str(out),
                   "skipped": [{"name": v.name, "reason": v.reason} for v in outcome.skipped],
                   "methods": method_rows(outcome, X_truth), "warnings": list(outcome.solution.warnings)})
    if not args.no_report:
        report_dir.mkdir(parents=True, exist_ok=True)
        result["report"] = [str(write_overlays(outcome, views, report_dir / "overlays.png")),
                            str(write_residual_plot(outcome, report_dir / "residuals.png", X_truth))]
    print(summary_table(outcome, X_truth))
    print(f"wrote {out}")
    return outcome


def run_sim(args, board, result: dict) -> None:
    from racer_real.station.scenario import load_scenario
    from racer_real.station.station import DrakeStation

    mode = args.mode or "eye_to_hand"
    if mode != "eye_to_hand":
        raise ConfigError("--sim models the static front D455 only: use --mode eye_to_hand (eye-in-hand needs a "
                          "wrist camera, which the twin does not have)")
    scenario = load_scenario(args.scenario, camera_pose=tuple(args.camera_pose) if args.camera_pose else None)
    mount = BoardMount()
    station = DrakeStation(scenario, task=None, seed=args.seed, attachments=(BoardAttachment(board, mount),))
    X_truth = station.X_BaseCamera
    out, capture_dir, report_dir = _paths(args, station.camera.serial)
    rng = np.random.default_rng(args.seed)
    # The scenario's camera only steers the plan (where to hold the board); the solve never sees it.
    plan = plan_poses(board, station.camera.intrinsics, X_truth, X_FlangeBoard(board, mount), rng,
                      PosePlanConfig(num_poses=args.poses), ik=make_ik(station.kinematics, station.dynamics.home_q))
    writer = CaptureWriter(capture_dir, board, mode, station.camera.serial)
    views = capture_views(station.arm, station.camera, plan, writer, progress=not args.quiet)
    result.update(source="sim", poses_planned=len(plan), capture_dir=str(capture_dir),
                  X_BaseCamera_truth=X_truth.tolist())
    _solve_and_write(args, views, board, station.camera.intrinsics, mode, station.camera.serial, out, report_dir,
                     X_truth, result)


def run_real(args, board, result: dict) -> None:
    if not (args.robot_ip and args.camera_serial):
        raise ConfigError("real hardware needs both --robot-ip and --camera-serial (or use --sim / --from-dir)")
    # Lazy: only real runs need franky / pyrealsense2.
    from racer_real.hardware.franky_arm import FrankyArm, FrankyArmConfig
    from racer_real.hardware.realsense_camera import RealSenseCamera
    from racer_real.station.motion import ArmKinematics
    from racer_real.station.panda import PandaDynamics

    mode = args.mode or "eye_to_hand"
    if mode != "eye_to_hand":
        raise ConfigError("planned capture is eye-to-hand; for eye-in-hand capture images with the arm in "
                          "free-drive and solve them with --from-dir DIR --mode eye_in_hand")
    mount = BoardMount()
    out, capture_dir, report_dir = _paths(args, args.camera_serial)
    with FrankyArm(FrankyArmConfig(robot_ip=args.robot_ip)) as arm, \
            RealSenseCamera.from_serial(args.camera_serial) as camera:
        X_guess = guess_camera_from_view(arm, camera, board, mount)
        if X_guess is None:
            if args.camera_guess is None:
                raise CalibrationError("the board is not visible from the arm's current pose: jog the arm so the "
                                       "camera sees the board, or pass --camera-guess X Y Z ROLL PITCH YAW")
            X_guess = _x_from_pose6(args.camera_guess)
        dynamics = PandaDynamics.load()
        q_home = arm.get_state().joint_positions
        plan = plan_poses(board, camera.intrinsics, X_guess, X_FlangeBoard(board, mount),
                          np.random.default_rng(args.seed), PosePlanConfig(num_poses=args.poses),
                          ik=make_ik(ArmKinematics(dynamics), q_home))
        writer = CaptureWriter(capture_dir, board, mode, camera.serial)
        views = capture_views(arm, camera, plan, writer, progress=not args.quiet, discard_frames=2)
        arm.move_to_joints(q_home)
        intrinsics = camera.intrinsics
    result.update(source="real", poses_planned=len(plan), capture_dir=str(capture_dir))
    _solve_and_write(args, views, board, intrinsics, mode, args.camera_serial, out, report_dir, None, result)


def _intrinsics_from_capture(poses, image_shape) -> CameraIntrinsics:
    K, D = poses[0].camera_matrix, poses[0].dist_coeffs
    if K is None:
        raise CalibrationError("the capture carries no camera_matrix: add it to each pose JSON or to camera.json")
    for p in poses:
        if p.camera_matrix is None or not np.allclose(p.camera_matrix, K):
            raise CalibrationError(f"{p.name}: camera_matrix differs from the first pose's; one calibration "
                                   "needs one camera setting")
    return CameraIntrinsics(width_px=image_shape[1], height_px=image_shape[0], fx=K[0, 0], fy=K[1, 1],
                            cx=K[0, 2], cy=K[1, 2], distortion=tuple(float(x) for x in (D if D is not None else ())))


def run_from_dir(args, board, result: dict) -> None:
    import cv2

    capture = read_capture_dir(args.from_dir)
    if capture.board is not None and args.board == "charuco_default":
        board = capture.board
    mode = args.mode or capture.mode or "eye_to_hand"
    views = []
    for p in capture.poses:
        bgr = cv2.imread(str(p.image_path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise CalibrationError(f"{p.image_path}: not a readable image")
        depth = None
        if p.depth_path is not None and p.depth_path.is_file():
            depth = cv2.imread(str(p.depth_path), cv2.IMREAD_UNCHANGED).astype(np.float32) / 1000.0
        views.append(View(name=p.name, rgb=cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), X_BaseHand=p.X_BaseHand,
                          depth_m=depth))
    intrinsics = _intrinsics_from_capture(capture.poses, views[0].rgb.shape)
    serial = args.camera_serial or capture.camera_serial or "unknown"
    out, _, report_dir = _paths(args, serial)
    result.update(source="from_dir", capture_dir=str(args.from_dir))
    _solve_and_write(args, views, board, intrinsics, mode, serial, out, report_dir, None, result)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if not args.quiet else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    result: dict = {"ok": False, "command": "calibrate", "seed": args.seed}
    code = 1
    try:
        board = load_board(args.board)
        result["board"] = board.describe()
        if args.export_board:
            result["exported"] = str(export_board(board, args.export_board))
            print(f"wrote {args.export_board} ({board.describe()}); print it at 100% scale")
        elif args.poses < 3:
            raise ConfigError(f"--poses must be at least 3, got {args.poses}")
        elif args.sim:
            run_sim(args, board, result)
        elif args.from_dir:
            run_from_dir(args, board, result)
        else:
            run_real(args, board, result)
        result["ok"] = True
        code = 0
    except RacerError as e:
        result["error"] = f"{type(e).__name__}: {e}"
        print(f"error: {e}", file=sys.stderr)
    finally:
        if args.json:
            atomic_write_text(args.json, json.dumps(result, indent=1, default=_json_default))
    return code


def _json_default(obj):
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)

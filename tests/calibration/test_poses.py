import numpy as np
import pytest

from racer_real.calibration.attachment import X_FlangeBoard
from racer_real.calibration.capture import make_ik
from racer_real.calibration.poses import X_FLANGE_EE, PosePlanConfig, plan_poses
from racer_real.calibration.solve import PoseData, SolverConfig, check_motion
from racer_real.errors import CalibrationError


def _as_pose_data(plan):
    return [PoseData(X_BaseHand=p.X_BaseFlange, X_CameraBoard=p.X_CameraBoard, object_points=np.zeros((0, 3)),
                     image_points=np.zeros((0, 2))) for p in plan]


def test_analytic_plan_is_diverse_and_in_reach(board, intrinsics, eye_to_hand_truth):
    X_BaseCamera, _ = eye_to_hand_truth
    config = PosePlanConfig(num_poses=20)
    plan = plan_poses(board, intrinsics, X_BaseCamera, X_FlangeBoard(board), np.random.default_rng(0), config)
    assert len(plan) == 20
    for p in plan:
        r = np.linalg.norm(p.X_BaseFlange[:3, 3] - np.array(config.shoulder_m))
        assert config.reach_m[0] <= r <= config.reach_m[1] and p.X_BaseFlange[2, 3] >= config.min_flange_z_m
    # Well spread rotations: not even the "weak motion" warning.
    assert check_motion(_as_pose_data(plan), SolverConfig()) == []
    tilts = [np.degrees(np.arccos(abs(p.X_CameraBoard[:3, 2] @ p.X_CameraBoard[:3, 3]) /
                                  np.linalg.norm(p.X_CameraBoard[:3, 3]))) for p in plan]
    assert max(tilts) > 25.0  # large rotations, not a fan of near-identical views


def test_ik_plan_reaches_its_targets(board, intrinsics, eye_to_hand_truth):
    pytest.importorskip("pydrake")
    from racer_real.station.motion import ArmKinematics
    from racer_real.station.panda import PandaDynamics

    dynamics = PandaDynamics.load()
    kinematics = ArmKinematics(dynamics)
    X_BaseCamera, _ = eye_to_hand_truth
    plan = plan_poses(board, intrinsics, X_BaseCamera, X_FlangeBoard(board), np.random.default_rng(1),
                      PosePlanConfig(num_poses=6), ik=make_ik(kinematics, dynamics.home_q))
    for p in plan:
        assert np.all(p.q >= dynamics.lower) and np.all(p.q <= dynamics.upper)
        X = kinematics.fk(p.q) @ np.linalg.inv(X_FLANGE_EE)
        assert np.linalg.norm(X[:3, 3] - p.X_BaseFlange[:3, 3]) < 2e-3


def test_camera_out_of_reach_is_a_clear_error(board, intrinsics):
    from racer_real.calibration.synthetic import look_at

    far = look_at(np.array([4.0, 0.0, 0.6]), np.array([5.0, 0.0, 0.6]))  # looking away from the robot
    with pytest.raises(CalibrationError, match="reachable poses show the whole board"):
        plan_poses(board, intrinsics, far, X_FlangeBoard(board), np.random.default_rng(0), PosePlanConfig())

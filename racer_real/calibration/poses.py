"""Plan diverse hand poses that show the board to the camera from many angles.

Candidates are drawn as board poses in the camera frame (board centre inside the image,
within a distance band, normal tilted up to `max_tilt_deg` from the line of sight about both
image axes, rolled about it up to `max_roll_deg`), mapped to hand poses through the expected
camera pose and the board mount, filtered by reachability, and thinned to the `num_poses`
most different ones (greedy farthest point in rotation + position).
"""

from __future__ import annotations

import dataclasses
import logging
from typing import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from racer_real.calibration.board import BoardConfig
from racer_real.calibration.solve import invert
from racer_real.contracts import CameraIntrinsics
from racer_real.errors import CalibrationError

logger = logging.getLogger(__name__)

# libfranka's default Franka Hand TCP seen from the flange (panda_link8): see racer_real.contracts.
X_FLANGE_EE = np.array([[np.cos(-np.pi / 4), -np.sin(-np.pi / 4), 0, 0],
                        [np.sin(-np.pi / 4), np.cos(-np.pi / 4), 0, 0],
                        [0, 0, 1, 0.1034],
                        [0, 0, 0, 1.0]])


@dataclasses.dataclass(frozen=True, kw_only=True)
class PosePlanConfig:
    num_poses: int = 20
    num_candidates: int = 600  # random board views tried before thinning
    distance_m: tuple[float, float] = (0.55, 0.9)  # camera to board centre
    max_tilt_deg: float = 40.0  # board normal away from the line of sight, per image axis
    max_roll_deg: float = 60.0  # board rotation about the line of sight
    image_margin_px: float = 15.0  # the whole board (with margin) must project this far inside the image
    shoulder_m: tuple[float, float, float] = (0.0, 0.0, 0.333)  # Panda joint-2 centre in the base frame
    reach_m: tuple[float, float] = (0.30, 0.80)  # flange distance from the shoulder (Panda max ~0.855)
    min_flange_z_m: float = 0.15  # keep the hand this high above the table (z = 0)
    min_board_z_m: float = 0.05  # and every board corner
    min_flange_x_m: float = 0.20  # stay in front of the robot's body

    def __post_init__(self):
        if self.num_poses < 3:
            raise ValueError(f"num_poses must be >= 3, got {self.num_poses}")
        if not 0 < self.distance_m[0] < self.distance_m[1]:
            raise ValueError(f"distance_m must be (near, far) with 0 < near < far, got {self.distance_m}")


def sample_board_views(board: BoardConfig, intrinsics: CameraIntrinsics, config: PosePlanConfig,
                       rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """`n` random X_CameraBoard that show the whole board inside the image."""
    w, h = board.size_m
    m = board.margin_m
    outline = np.array([[-m, -m, 0], [w + m, -m, 0], [w + m, h + m, 0], [-m, h + m, 0]])
    K = intrinsics.matrix
    views, tries = [], 0
    while len(views) < n and tries < 50 * n:
        tries += 1
        d = rng.uniform(*config.distance_m)
        u = rng.uniform(0.2, 0.8) * intrinsics.width_px
        v = rng.uniform(0.2, 0.8) * intrinsics.height_px
        ray = np.linalg.solve(K, [u, v, 1.0])
        centre = ray / np.linalg.norm(ray) * d
        # Head-on: board +Z along the line of sight (the printed face looks at the camera).
        z = centre / d
        x = np.cross([0, 1.0, 0], z)
        x /= np.linalg.norm(x)
        R_head_on = np.column_stack([x, np.cross(z, x), z])
        tilt = rng.uniform(-config.max_tilt_deg, config.max_tilt_deg, 2)
        roll = rng.uniform(-config.max_roll_deg, config.max_roll_deg)
        R = R_head_on @ Rotation.from_euler("xyz", [tilt[0], tilt[1], roll], degrees=True).as_matrix()
        X = np.eye(4)
        X[:3, :3] = R
        X[:3, 3] = centre - R @ board.center_m
        corners = (X[:3, :3] @ outline.T).T + X[:3, 3]
        px = (K @ corners.T).T
        px = px[:, :2] / px[:, 2:]
        mg = config.image_margin_px
        if np.all(px[:, 0] > mg) and np.all(px[:, 0] < intrinsics.width_px - mg) and \
                np.all(px[:, 1] > mg) and np.all(px[:, 1] < intrinsics.height_px - mg):
            views.append(X)
    return views


def analytic_reachable(X_BaseFlange: np.ndarray, X_BaseBoard: np.ndarray, board: BoardConfig,
                       config: PosePlanConfig) -> bool:
    """A conservative Panda workspace check for when no IK is at hand."""
    p = X_BaseFlange[:3, 3]
    r = np.linalg.norm(p - np.array(config.shoulder_m))
    if not config.reach_m[0] <= r <= config.reach_m[1]:
        return False
    if p[2] < config.min_flange_z_m or p[0] < config.min_flange_x_m:
        return False
    w, h = board.size_m
    corners = np.array([[0, 0, 0], [w, 0, 0], [w, h, 0], [0, h, 0]])
    return bool(np.all((X_BaseBoard[:3, :3] @ corners.T).T[:, 2] + X_BaseBoard[2, 3] >= config.min_board_z_m))


def _distance(a: np.ndarray, b: np.ndarray) -> float:
    # 0.1 m of position counts like ~6 deg of rotation.
    angle = np.arccos(np.clip((np.trace(a[:3, :3].T @ b[:3, :3]) - 1) / 2, -1, 1))
    return float(angle + 10.0 * np.linalg.norm(a[:3, 3] - b[:3, 3]))


def thin(poses: list, n: int, key: Callable[[object], np.ndarray]) -> list:
    """Greedy farthest-point subset of `n` items (first = the one nearest the mean)."""
    if len(poses) <= n:
        return list(poses)
    mats = [key(p) for p in poses]
    centre = np.mean([m[:3, 3] for m in mats], axis=0)
    chosen = [int(np.argmin([np.linalg.norm(m[:3, 3] - centre) for m in mats]))]
    dist = np.array([_distance(m, mats[chosen[0]]) for m in mats])
    while len(chosen) < n:
        k = int(np.argmax(dist))
        chosen.append(k)
        dist = np.minimum(dist, [_distance(m, mats[k]) for m in mats])
    return [poses[k] for k in chosen]


@dataclasses.dataclass(frozen=True, kw_only=True)
class PlannedPose:
    X_BaseFlange: np.ndarray  # (4, 4) the flange (panda_link8) pose to visit
    X_CameraBoard: np.ndarray  # (4, 4) how the board should then look from the camera (expected)
    q: np.ndarray | None = None  # (7,) joint solution when IK was used


def plan_poses(board: BoardConfig, intrinsics: CameraIntrinsics, X_BaseCamera_guess: np.ndarray,
               X_FlangeBoard: np.ndarray, rng: np.random.Generator, config: PosePlanConfig | None = None,
               ik: Callable[[np.ndarray], np.ndarray | None] | None = None) -> list[PlannedPose]:
    """Eye-to-hand plan. `ik(X_BaseFlange) -> q or None` (e.g. Drake IK on the station) filters
    reachability; without it the analytic workspace check is used."""
    config = config or PosePlanConfig()
    views = sample_board_views(board, intrinsics, config, rng, config.num_candidates)
    X_BoardFlange = invert(X_FlangeBoard)
    candidates = []
    for X_CB in views:
        X_BaseBoard = X_BaseCamera_guess @ X_CB
        X_BF = X_BaseBoard @ X_BoardFlange
        if analytic_reachable(X_BF, X_BaseBoard, board, config):
            candidates.append(PlannedPose(X_BaseFlange=X_BF, X_CameraBoard=X_CB))
    logger.info("%d of %d sampled board views pass the workspace check", len(candidates), len(views))
    if ik is not None:
        # IK is the slow part: thin first to a few times the target, then solve.
        pool = thin(candidates, 3 * config.num_poses, key=lambda p: p.X_BaseFlange)
        solved = []
        for p in pool:
            q = ik(p.X_BaseFlange)
            if q is not None:
                solved.append(dataclasses.replace(p, q=np.asarray(q, dtype=float)))
        logger.info("%d of %d candidates have an IK solution", len(solved), len(pool))
        candidates = solved
    if len(candidates) < config.num_poses:
        raise CalibrationError(f"only {len(candidates)} reachable poses show the whole board to the camera "
                               f"(wanted {config.num_poses}); move the camera closer to the robot, widen "
                               "distance_m, or ask for fewer poses")
    return thin(candidates, config.num_poses, key=lambda p: p.X_BaseFlange)

"""Forward and inverse kinematics of the Franka Panda in numpy (modified DH, Craig's convention).

The arm adapter needs the end-effector pose of the *measured* joints: franky-sim reports the
desired pose as `O_T_EE`, and a real arm's `O_T_EE` uses whatever TCP is set in Desk, while the
toolkit fixes the TCP once (racer_real.contracts: 0.1034 m along the flange, -45 deg about it).
The inverse is a damped-least-squares solver used to refuse unreachable waypoints before motion.
"""

from __future__ import annotations

import numpy as np

# Franka's published modified-DH table (a_{i-1}, d_i, alpha_{i-1}) for joints 1..7 and the flange.
_DH_A = np.array([0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088, 0.0])
_DH_D = np.array([0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0, 0.107])
_DH_ALPHA = np.array([0.0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2, 0.0])

# Joint limits of the Panda (rad), from Franka's datasheet.
PANDA_Q_LOWER = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
PANDA_Q_UPPER = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
# libfranka's default home pose (q of the Franka Hand pointing down, EE ~0.55 m in front of the base).
PANDA_Q_HOME = np.array([0.0, 0.0, 0.0, -np.pi / 2, 0.0, np.pi / 2, np.pi / 4])

EE_OFFSET_M = 0.1034  # Franka Hand TCP along the flange's +Z (contracts.py)
EE_YAW_DEG = -45.0  # and rotated about it so the fingers close along the EE's +/-Y


def flange_T_ee() -> np.ndarray:
    """The contract's TCP in the flange frame (libfranka's `F_T_EE` for the Franka Hand)."""
    c, s = np.cos(np.radians(EE_YAW_DEG)), np.sin(np.radians(EE_YAW_DEG))
    X = np.eye(4)
    X[:2, :2] = [[c, -s], [s, c]]
    X[2, 3] = EE_OFFSET_M
    return X


def _dh(a: float, d: float, alpha: float, theta: float) -> np.ndarray:
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array([[ct, -st, 0.0, a],
                     [st * ca, ct * ca, -sa, -d * sa],
                     [st * sa, ct * sa, ca, d * ca],
                     [0.0, 0.0, 0.0, 1.0]])


def _joint_frames(q: np.ndarray) -> list[np.ndarray]:
    """Poses of joint frames 1..7 and the flange in the base frame."""
    q = np.asarray(q, dtype=float).reshape(7)
    X = np.eye(4)
    frames = []
    for i in range(8):
        X = X @ _dh(_DH_A[i], _DH_D[i], _DH_ALPHA[i], q[i] if i < 7 else 0.0)
        frames.append(X)
    return frames


def forward_kinematics(q: np.ndarray) -> np.ndarray:
    """X_BaseEE (4x4) of joint positions q (7,) rad, for the contract's TCP."""
    return _joint_frames(q)[-1] @ flange_T_ee()


def flange_pose(q: np.ndarray) -> np.ndarray:
    """X_BaseFlange (4x4): panda_link8."""
    return _joint_frames(q)[-1]


def geometric_jacobian(q: np.ndarray) -> np.ndarray:
    """(6, 7) Jacobian of the EE origin: rows are linear then angular velocity, in the base frame."""
    frames = _joint_frames(q)
    p_ee = (frames[-1] @ flange_T_ee())[:3, 3]
    J = np.zeros((6, 7))
    for i in range(7):
        z, p = frames[i][:3, 2], frames[i][:3, 3]
        J[:3, i] = np.cross(z, p_ee - p)
        J[3:, i] = z
    return J


def rotation_error(R_target: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Axis-angle vector (base frame) that rotates R onto R_target."""
    R_err = R_target @ R.T
    v = np.array([R_err[2, 1] - R_err[1, 2], R_err[0, 2] - R_err[2, 0], R_err[1, 0] - R_err[0, 1]])  # 2 sin(a) axis
    s, c = np.linalg.norm(v) / 2.0, (np.trace(R_err) - 1.0) / 2.0
    angle = np.arctan2(s, c)  # precise at small angles, unlike arccos
    if s > 1e-9:
        return v / (2.0 * s) * angle
    if c > 0:
        return np.zeros(3)
    w, vecs = np.linalg.eigh((R_err + np.eye(3)) / 2)  # angle ~ pi: the axis is R_err's +1 eigenvector
    return vecs[:, np.argmax(w)] * angle


def inverse_kinematics(X_target: np.ndarray, q_seed: np.ndarray, *, max_iterations: int = 300,
                       tolerance_m: float = 5e-4, tolerance_rad: float = 5e-3,
                       margin_rad: float = 0.01) -> np.ndarray | None:
    """Joint positions reaching X_BaseEE = X_target within the joint limits (shrunk by margin_rad),
    starting from q_seed; None when damped least squares does not converge (unreachable)."""
    lower, upper = PANDA_Q_LOWER + margin_rad, PANDA_Q_UPPER - margin_rad
    q = np.clip(np.asarray(q_seed, dtype=float).reshape(7), lower, upper)
    damping = 1e-2  # keeps steps bounded near singularities
    for _ in range(max_iterations):
        X = forward_kinematics(q)
        e = np.concatenate([X_target[:3, 3] - X[:3, 3], rotation_error(X_target[:3, :3], X[:3, :3])])
        if np.linalg.norm(e[:3]) < tolerance_m and np.linalg.norm(e[3:]) < tolerance_rad:
            return q
        J = geometric_jacobian(q)
        dq = J.T @ np.linalg.solve(J @ J.T + damping ** 2 * np.eye(6), e)
        step = np.max(np.abs(dq))
        if step > 0.2:  # rad: a trust region so the linearisation stays valid
            dq *= 0.2 / step
        q = np.clip(q + dq, lower, upper)
    return None

"""Waypoint -> joint path -> jerk-limited trajectory: Drake IK on an arm-only plant, ruckig in time.

Every motion is a straight line of the end effector (as franky's CartesianMotion on the real arm):
one IK per `cartesian_step_m`, each seeded with the previous solution so the arm stays on one
branch. The path is then timed by ruckig along its joint-space arc length, with the path
parameter's velocity, acceleration and jerk limits taken from the Panda's per-joint limits.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.all import (
    InverseKinematics,
    MultibodyPlant,
    Parser,
    RigidTransform,
    RotationMatrix,
    Solve,
)
from ruckig import InputParameter, Result, Ruckig, Trajectory
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, Slerp

from racer_real.contracts import rotation_between_deg
from racer_real.errors import UnreachableError
from racer_real.station.panda import ARM_JOINTS, FLANGE_BODY, PandaDynamics, X_FlangeEE, panda_urdf_text

MAX_JOINT_JUMP_RAD = 0.35  # consecutive IK solutions further apart than this mean a branch flip


class ArmKinematics:
    """Forward and inverse kinematics of the Panda's TCP, on a plant that holds only the arm."""

    def __init__(self, dynamics: PandaDynamics):
        self.dynamics = dynamics
        self.plant = MultibodyPlant(0.0)
        Parser(self.plant).AddModelsFromString(panda_urdf_text(dynamics, with_arm_collision=False), "urdf")
        self.plant.WeldFrames(self.plant.world_frame(), self.plant.GetFrameByName("panda_link0"))
        self.plant.Finalize()
        self.context = self.plant.CreateDefaultContext()
        self.flange = self.plant.GetFrameByName(FLANGE_BODY)
        self.X_FlangeEE = RigidTransform(X_FlangeEE())
        self._arm_indices = [self.plant.GetJointByName(n).position_start() for n in ARM_JOINTS]
        self.lower = dynamics.lower
        self.upper = dynamics.upper
        # Diverse restart seeds for SNOPT: home, and home with the wrist pitched forward (horizontal
        # grasps) or the elbow stretched (far reaches).
        home = dynamics.home_q
        rng = np.random.default_rng(0)  # fixed: IK must give the same answer every run
        random_seeds = tuple(rng.uniform(0.7 * dynamics.lower, 0.7 * dynamics.upper) for _ in range(4))
        self.restart_seeds = (home, home + [0, 0.3, 0, 0.6, 0, -0.9, 0], home + [0, 0.5, 0, 0.9, 0, 0.3, 0],
                              home + [0, -0.3, 0, -0.3, 0, 0.6, 0]) + random_seeds

    def _full_q(self, q_arm: np.ndarray) -> np.ndarray:
        q = np.zeros(self.plant.num_positions())
        q[self._arm_indices] = q_arm
        return q

    def fk(self, q_arm: np.ndarray) -> np.ndarray:
        self.plant.SetPositions(self.context, self._full_q(q_arm))
        X_BaseFlange = self.flange.CalcPoseInWorld(self.context)
        return (X_BaseFlange @ self.X_FlangeEE).GetAsMatrix4()

    def ik(self, X_BaseEE: np.ndarray, q_seed: np.ndarray, position_tol_m: float = 5e-4,
           rotation_tol_rad: float = 0.005, extra_seeds: tuple[np.ndarray, ...] = ()) -> np.ndarray:
        """Joint positions placing the TCP at `X_BaseEE`, closest to `q_seed`; raises `UnreachableError`."""
        X_target = RigidTransform(X_BaseEE) @ self.X_FlangeEE.inverse()  # the flange's target pose
        for seed in (q_seed,) + tuple(extra_seeds):
            ik = InverseKinematics(self.plant, with_joint_limits=True)
            q = ik.q()
            p = X_target.translation()
            ik.AddPositionConstraint(self.flange, np.zeros(3), self.plant.world_frame(),
                                     p - position_tol_m, p + position_tol_m)
            ik.AddOrientationConstraint(self.flange, RotationMatrix(), self.plant.world_frame(),
                                        X_target.rotation(), rotation_tol_rad)
            prog = ik.get_mutable_prog()
            full_seed = self._full_q(seed)
            prog.AddQuadraticErrorCost(np.eye(len(full_seed)), full_seed, q)
            fingers = [i for i in range(len(full_seed)) if i not in self._arm_indices]
            for i in fingers:
                prog.AddBoundingBoxConstraint(0.0, 0.0, q[i])
            prog.SetInitialGuess(q, full_seed)
            result = Solve(prog)
            if result.is_success():
                return result.GetSolution(q)[self._arm_indices]
        p = np.round(X_BaseEE[:3, 3], 3).tolist()
        raise UnreachableError(f"no IK solution inside the Panda's joint limits for the TCP at {p} (base frame); "
                               "move the waypoint closer to the robot or change its orientation")

    def straight_line(self, q_start: np.ndarray, X_goal: np.ndarray, step_m: float,
                      step_rad: float = 0.1) -> list[np.ndarray]:
        """Joint path whose TCP moves on the straight line (and slerp) from FK(q_start) to X_goal."""
        X_start = self.fk(q_start)
        distance = np.linalg.norm(X_goal[:3, 3] - X_start[:3, 3])
        angle = np.radians(rotation_between_deg(X_start[:3, :3], X_goal[:3, :3]))
        n = int(max(1, np.ceil(distance / step_m), np.ceil(angle / step_rad)))
        slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([X_start[:3, :3], X_goal[:3, :3]])))
        path = [np.asarray(q_start, dtype=float)]
        for i in range(1, n + 1):
            s = i / n
            X = np.eye(4)
            X[:3, :3] = slerp(s).as_matrix()
            X[:3, 3] = (1 - s) * X_start[:3, 3] + s * X_goal[:3, 3]
            try:
                q = self.ik(X, path[-1])
            except UnreachableError:
                q = None
            if q is None or (np.max(np.abs(q - path[-1])) > MAX_JOINT_JUMP_RAD and n > 1):
                # The line passes near a singularity or a joint limit: fall back to a joint-space move.
                return [path[0], self.ik(X_goal, path[-1], extra_seeds=self.restart_seeds)]
            path.append(q)
        return path


@dataclasses.dataclass(frozen=True)
class JointTrajectory:
    """q(t), v(t) for t in [0, duration]: a spline through a joint path, timed by ruckig."""

    spline: CubicSpline | None  # q(s) on arc length s; None for a path that does not move
    ruckig_trajectory: Trajectory | None
    q_start: np.ndarray
    q_end: np.ndarray
    duration: float

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        if self.spline is None or t >= self.duration:
            return self.q_end.copy(), np.zeros_like(self.q_end)
        if t <= 0:
            return self.q_start.copy(), np.zeros_like(self.q_start)
        s, s_dot, _ = self.ruckig_trajectory.at_time(t)
        return self.spline(s[0]), self.spline(s[0], 1) * s_dot[0]


def time_parameterize(path: list[np.ndarray], velocity: np.ndarray, acceleration: np.ndarray,
                      jerk: np.ndarray) -> JointTrajectory:
    """Rest-to-rest, jerk-limited timing of a joint path (limits per joint, already scaled)."""
    qs = np.asarray(path, dtype=float)
    seg = np.linalg.norm(np.diff(qs, axis=0), axis=1)
    keep = np.r_[True, seg > 1e-9]
    qs = qs[keep]
    if len(qs) < 2:
        return JointTrajectory(None, None, qs[0], qs[-1], 0.0)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(qs, axis=0), axis=1))]
    spline = CubicSpline(s, qs, axis=0, bc_type="clamped" if len(qs) > 2 else "not-a-knot")
    if len(qs) == 2:
        spline = CubicSpline(s, qs, axis=0, bc_type=((2, np.zeros(qs.shape[1])), (2, np.zeros(qs.shape[1]))))
    samples = np.linspace(0, s[-1], max(20, 5 * len(qs)))
    dq_ds = np.max(np.abs(spline(samples, 1)), axis=0) + 1e-9
    # Limits on s so that no joint exceeds its own: |dq/dt| = |dq/ds| * |ds/dt|, and likewise (to
    # first order, curvature is small on these short paths) for acceleration and jerk.
    otg = Ruckig(1)
    inp = InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [float(s[-1])], [0.0], [0.0]
    inp.max_velocity = [float(np.min(velocity / dq_ds))]
    inp.max_acceleration = [float(np.min(acceleration / dq_ds))]
    inp.max_jerk = [float(np.min(jerk / dq_ds))]
    trajectory = Trajectory(1)
    result = otg.calculate(inp, trajectory)
    if result not in (Result.Working, Result.Finished):
        raise UnreachableError(f"ruckig could not time the joint path ({result}); check the joint limits")
    return JointTrajectory(spline, trajectory, qs[0], qs[-1], float(trajectory.duration))

"""The simulated Panda behind the `Arm` interface: IK -> ruckig trajectory -> in-plant PD under SAP."""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import numpy as np

from racer_real.contracts import Arm, ArmState, MotionResult, MotionStatus, Waypoint, rotation_between_deg
from racer_real.errors import SafetyLimitError, UnreachableError
from racer_real.station.motion import JointTrajectory, time_parameterize
from racer_real.station.panda import FINGER_MAX_M

if TYPE_CHECKING:
    from racer_real.station.station import DrakeStation

logger = logging.getLogger(__name__)

WORKSPACE_MARGIN_M = 0.05
DETOUR_EXTRA_HEIGHTS_M = (0.0, 0.12, 0.24)  # tried in turn above the safe height until one is clear  # waypoints may sit this far outside the scene bounds (approach poses)


class SimArm(Arm):
    """Executes waypoints in the twin. `ignore_collision=False` detours over the scene when the
    straight line would hit it; `True` moves straight, as RLBench's planner does."""

    def __init__(self, station: "DrakeStation"):
        self._station = station
        self._connected = True
        self._gripper_open = True
        self._scratch = station.diagram.CreateDefaultContext()
        self.motions_executed = 0

    # -- Device ---------------------------------------------------------------------------------
    def connect(self) -> None:
        self._connected = True

    def disconnect(self) -> None:
        self._connected = False

    @property
    def is_connected(self) -> bool:
        return self._connected

    def reset(self) -> None:
        self._gripper_open = True
        self.motions_executed = 0

    # -- state ------------------------------------------------------------------------------------
    def get_state(self) -> ArmState:
        self._require_connected()
        s = self._station
        q = s.arm_q()
        return ArmState(joint_positions=q, X_BaseEE=s.kinematics.fk(q), gripper_width_m=s.finger_width(),
                        gripper_open=self._gripper_open, timestamp_s=s.time)

    # -- motion -----------------------------------------------------------------------------------
    def _limits(self):
        d, a = self._station.dynamics, self._station.scenario.arm
        return d.velocity * a.velocity_scale, d.acceleration * a.acceleration_scale, d.jerk * a.jerk_scale

    def _run(self, trajectory: JointTrajectory) -> None:
        s = self._station
        s.command.follow(trajectory, s.time)
        s.advance(trajectory.duration + s.scenario.arm.settle_s)
        s.command.hold(trajectory.q_end)

    def move_to_joints(self, q: np.ndarray) -> ArmState:
        self._require_connected()
        q = np.asarray(q, dtype=float)
        d = self._station.dynamics
        if q.shape != (7,) or np.any(q < d.lower) or np.any(q > d.upper):
            raise SafetyLimitError(f"joint target {np.round(q, 3).tolist()} is outside the Panda's joint limits "
                                   f"{d.lower.tolist()} .. {d.upper.tolist()}")
        self._run(time_parameterize([self._station.arm_q(), q], *self._limits()))
        return self.get_state()

    def check_waypoint(self, waypoint: Waypoint) -> None:
        bounds = self._station.scenario.bounds
        if not bounds.contains(waypoint.position, WORKSPACE_MARGIN_M):
            raise SafetyLimitError(
                f"waypoint position {np.round(waypoint.position, 3).tolist()} is outside the workspace "
                f"{bounds.lower} .. {bounds.upper} (+{WORKSPACE_MARGIN_M} m margin); refused before moving")

    def plan(self, waypoint: Waypoint) -> list[np.ndarray]:
        """The joint path for a waypoint: straight line, or a detour over the scene when it collides."""
        s = self._station
        arm = s.scenario.arm
        q0 = s.arm_q()
        X_goal = waypoint.pose()
        direct = s.kinematics.straight_line(q0, X_goal, arm.cartesian_step_m)
        if waypoint.ignore_collision or not self._path_collides(direct):
            return direct
        X_start = s.kinematics.fk(q0)
        path = direct
        for lift_z in sorted({max(arm.safe_height_m, X_start[2, 3], X_goal[2, 3]) + extra
                              for extra in DETOUR_EXTRA_HEIGHTS_M}):
            X_up = X_start.copy()
            X_up[2, 3] = lift_z
            X_over = X_goal.copy()
            X_over[2, 3] = lift_z
            try:
                detour = s.kinematics.straight_line(q0, X_up, arm.cartesian_step_m)
                detour += s.kinematics.straight_line(detour[-1], X_over, arm.cartesian_step_m)[1:]
                detour += s.kinematics.straight_line(detour[-1], X_goal, arm.cartesian_step_m)[1:]
            except UnreachableError:
                break  # higher detours are out of reach too
            path = detour
            if not self._path_collides(path):
                return path
        logger.info("no detour over the scene is free of contact; executing the highest reachable one")
        return path

    def _held_bodies(self) -> set:
        """Bodies touching a finger pad while the gripper is closed: they move with the hand."""
        s = self._station
        if self._gripper_open:
            return set()
        contacts = s.plant.get_contact_results_output_port().Eval(s.plant_context)
        held = set()
        for i in range(contacts.num_point_pair_contacts()):
            info = contacts.point_pair_contact_info(i)
            a, b = s.plant.get_body(info.bodyA_index()), s.plant.get_body(info.bodyB_index())
            for finger, other in ((a, b), (b, a)):
                if "finger" in finger.name() and other.model_instance() != s.panda:
                    held.add(other.index())
        return held

    def _path_collides(self, path: list[np.ndarray]) -> bool:
        """Penetration between the arm (fingers included) and the scene at sampled path points,
        ignoring objects the gripper holds. The last 20% of the path is the approach itself."""
        s = self._station
        self._scratch.SetTimeStateAndParametersFrom(s.context)
        plant_ctx = s.plant.GetMyMutableContextFromRoot(self._scratch)
        held = self._held_bodies()
        n = len(path)
        indices = sorted(set(np.linspace(1, max(1, int(0.8 * (n - 1))), num=min(n, 12)).astype(int)))
        inspector = s.scene_graph.model_inspector()
        for i in indices:
            q = s.plant.GetPositions(plant_ctx)
            q[s._arm_q_indices] = path[min(i, n - 1)]
            s.plant.SetPositions(plant_ctx, q)
            query = s.plant.get_geometry_query_input_port().Eval(plant_ctx)
            for pair in query.ComputePointPairPenetration():
                body_a = s.plant.GetBodyFromFrameId(inspector.GetFrameId(pair.id_A))
                body_b = s.plant.GetBodyFromFrameId(inspector.GetFrameId(pair.id_B))
                on_arm = [b.model_instance() == s.panda for b in (body_a, body_b)]
                if on_arm[0] == on_arm[1]:
                    continue
                other = body_b if on_arm[0] else body_a
                if other.index() in held or pair.depth < 1e-3:
                    continue
                return True
        return False

    def execute(self, waypoint: Waypoint) -> MotionResult:
        self._require_connected()
        self.check_waypoint(waypoint)
        s = self._station
        t_start = s.time
        path = self.plan(waypoint)  # raises UnreachableError before anything moves
        self._run(time_parameterize(path, *self._limits()))
        if waypoint.gripper_open != self._gripper_open:
            self.set_gripper(waypoint.gripper_open)
        self.motions_executed += 1
        state = self.get_state()
        X_goal = waypoint.pose()
        position_error = float(np.linalg.norm(state.X_BaseEE[:3, 3] - X_goal[:3, 3]))
        rotation_error = rotation_between_deg(state.X_BaseEE[:3, :3], X_goal[:3, :3])
        tol = s.scenario.arm
        reached = position_error <= tol.position_tolerance_m and rotation_error <= tol.rotation_tolerance_deg
        return MotionResult(status=MotionStatus.REACHED if reached else MotionStatus.BLOCKED, commanded=waypoint,
                            final_state=state, position_error_m=position_error, rotation_error_deg=rotation_error,
                            duration_s=s.time - t_start)

    def set_gripper(self, open_: bool) -> float:
        self._require_connected()
        s = self._station
        s.command.set_finger(FINGER_MAX_M if open_ else 0.0, s.time, s.command.finger_target())
        self._gripper_open = bool(open_)
        s.advance(s.scenario.arm.gripper_s)
        return s.finger_width()

    def stop(self) -> None:
        self._station.command.hold(self._station.arm_q())

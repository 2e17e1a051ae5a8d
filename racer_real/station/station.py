"""The Drake twin of the Panda + D455 station, built from a `Scenario` by a straight sequence of steps."""

from __future__ import annotations

import logging
from typing import Protocol, Sequence

import numpy as np
from pydrake.all import (
    AddMultibodyPlant,
    BasicVector,
    CoulombFriction,
    DiagramBuilder,
    FixedOffsetFrame,
    JointActuatorIndex,
    LeafSystem,
    Parser,
    PdControllerGains,
    ProximityProperties,
    RigidTransform,
    Simulator,
    AddContactMaterial,
    Box,
    CollisionFilterDeclaration,
    GeometrySet,
    SpatialVelocity,
)

from racer_real.contracts import Observation
from racer_real.errors import ConfigError, SimulationDivergedError, closest_names
from racer_real.station.motion import ArmKinematics
from racer_real.station.panda import (
    ARM_JOINTS,
    FINGER_JOINT,
    FINGER_MAX_M,
    FLANGE_BODY,
    PandaDynamics,
    X_FlangeEE,
    missing_materials_unlogged,
    panda_urdf_text,
)
from racer_real.station.scenario import Scenario

logger = logging.getLogger(__name__)


class Attachment(Protocol):
    """Something mounted on the flange (e.g. a calibration board); added before Finalize()."""

    def add(self, plant, parser, flange_frame) -> None: ...


class CommandSource(LeafSystem):
    """Desired state for the in-plant PD: the current joint trajectory and a ramped finger target."""

    def __init__(self, q_home: np.ndarray, finger_speed_m_s: float):
        super().__init__()
        self._q_hold = np.asarray(q_home, dtype=float)
        self._trajectory = None
        self._t0 = 0.0
        self._finger_speed = finger_speed_m_s
        self._finger_from, self._finger_to, self._finger_t0 = FINGER_MAX_M, FINGER_MAX_M, 0.0
        self.DeclareVectorOutputPort("desired_state", BasicVector(16), self._calc)

    def hold(self, q: np.ndarray) -> None:
        self._trajectory, self._q_hold = None, np.asarray(q, dtype=float)

    def follow(self, trajectory, t0: float) -> None:
        self._trajectory, self._t0 = trajectory, t0

    def set_finger(self, target_m: float, now: float, current_m: float) -> None:
        self._finger_from, self._finger_to, self._finger_t0 = current_m, target_m, now

    def finger_target(self) -> float:
        return self._finger_to

    def _calc(self, context, output):
        t = context.get_time()
        if self._trajectory is not None:
            q, v = self._trajectory.at(t - self._t0)
        else:
            q, v = self._q_hold, np.zeros(7)
        span = self._finger_to - self._finger_from
        ramp_s = abs(span) / self._finger_speed
        if ramp_s > 0 and t - self._finger_t0 < ramp_s:
            finger = self._finger_from + span * (t - self._finger_t0) / ramp_s
            finger_v = np.sign(span) * self._finger_speed
        else:
            finger, finger_v = self._finger_to, 0.0
        output.SetFromVector(np.r_[q, finger, v, finger_v])


class DrakeStation:
    """Panda + hand + table + task scene + front D455, simulated with SAP.

    Use `station.arm` and `station.camera` exactly like the hardware devices; `observe()` renders.
    """

    def __init__(self, scenario: Scenario, task: str | None = None, seed: int | None = None,
                 attachments: Sequence[Attachment] = (), variation: int | None = None):
        from racer_real.tasks import get_task  # tasks import the station's helpers, not the reverse

        self.scenario = scenario
        self.dynamics = PandaDynamics.load()
        self.task = get_task(task) if task is not None else None
        self.kinematics = ArmKinematics(self.dynamics)
        builder = DiagramBuilder()
        self.plant, self.scene_graph = AddMultibodyPlant(scenario.plant, builder)
        parser = Parser(self.plant)
        self._add_table()
        self.panda = self._add_panda(parser)
        if self.task is not None:
            self.task.add_to_plant(self.plant, parser)
        for attachment in attachments:
            attachment.add(self.plant, parser, self.plant.GetFrameByName(FLANGE_BODY))
        self.plant.Finalize()
        self._set_pd_gains()
        self._filter_arm_self_collisions()

        self.command = builder.AddSystem(CommandSource(self.dynamics.home_q, scenario.arm.finger_speed_m_s))
        builder.Connect(self.command.get_output_port(), self.plant.get_desired_state_input_port(self.panda))

        from racer_real.station.domain import apply_domain
        from racer_real.station.sim_camera import RENDERER, add_rgbd_sensor

        # Recolours the scene and adds the renderer with the domain's lights (identity for "sim").
        with missing_materials_unlogged():  # (Drake reads the meshes' materials for the renderer here)
            self.domain = apply_domain(scenario.domain, self.plant, self.scene_graph, RENDERER, "table_visual")
        self.rgbd_sensor = add_rgbd_sensor(builder, self.scene_graph, scenario.camera)
        self.meshcat = None
        if scenario.meshcat:
            from pydrake.all import AddDefaultVisualization, StartMeshcat

            self.meshcat = StartMeshcat()
            AddDefaultVisualization(builder, self.meshcat)
        self.diagram = builder.Build()
        self.simulator = Simulator(self.diagram)
        self.simulator.set_target_realtime_rate(0.0)
        self.context = self.simulator.get_mutable_context()
        self.plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        self.plant.get_actuation_input_port(self.panda).FixValue(self.plant_context, np.zeros(8))
        self._arm_q_indices = [self.plant.GetJointByName(n).position_start() for n in ARM_JOINTS]
        self._finger_q_indices = [self.plant.GetJointByName(FINGER_JOINT).position_start(),
                                  self.plant.GetJointByName("panda_finger_joint2").position_start()]

        from racer_real.station.sim_arm import SimArm
        from racer_real.station.sim_camera import SimCamera

        self.arm = SimArm(self)
        self.camera = SimCamera(self)
        self.variation = None
        self.reset(seed=seed if seed is not None else scenario.random_seed, variation=variation)

    # -- building ---------------------------------------------------------------------------
    def _contact_properties(self) -> ProximityProperties:
        props = ProximityProperties()
        AddContactMaterial(friction=CoulombFriction(self.scenario.friction, self.scenario.friction),
                           properties=props)
        return props

    def _add_table(self) -> None:
        size = self.scenario.table_size_m
        X = RigidTransform([*self.scenario.table_center_xy_m, -size[2] / 2])
        body = self.plant.world_body()
        self.plant.RegisterCollisionGeometry(body, X, Box(*size), "table", self._contact_properties())
        self.plant.RegisterVisualGeometry(body, X, Box(*size), "table_visual", np.array(self.scenario.table_rgba))

    def _add_panda(self, parser: Parser):
        (panda,) = parser.AddModelsFromString(panda_urdf_text(self.dynamics), "urdf")
        self.plant.WeldFrames(self.plant.world_frame(), self.plant.GetFrameByName("panda_link0", panda))
        self.plant.set_gravity_enabled(panda, False)  # the Panda compensates gravity itself
        self.ee_frame = self.plant.AddFrame(FixedOffsetFrame(
            "panda_tcp", self.plant.GetFrameByName(FLANGE_BODY, panda), RigidTransform(X_FlangeEE())))
        return panda

    def _set_pd_gains(self) -> None:
        arm = self.scenario.arm
        for i in range(self.plant.num_actuators()):
            actuator = self.plant.get_joint_actuator(JointActuatorIndex(i))
            if actuator.model_instance() != self.panda:
                continue
            name = actuator.joint().name()
            if name == FINGER_JOINT:
                actuator.set_controller_gains(PdControllerGains(p=arm.finger_kp, d=arm.finger_kd))
            else:
                k = ARM_JOINTS.index(name)
                actuator.set_controller_gains(PdControllerGains(p=arm.kp[k], d=arm.kd[k]))

    def _filter_arm_self_collisions(self) -> None:
        bodies = [self.plant.get_body(i) for i in self.plant.GetBodyIndices(self.panda)]
        geometries = GeometrySet()
        for body in bodies:
            geometries.Add(self.plant.GetCollisionGeometriesForBody(body))
        self.scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeWithin(geometries))

    # -- episodes -----------------------------------------------------------------------------
    def reset(self, seed: int | None = None, variation: int | None = None) -> None:
        """Home the arm, open the gripper and lay out a new episode of the task."""
        self.rng = np.random.default_rng(seed)
        self.seed = seed
        self.context.SetTime(0.0)
        self.diagram.SetDefaultContext(self.context)
        self._X_BaseCamera = self.domain.true_camera_pose(self.scenario.camera.X_BaseCamera(), seed)
        if not np.array_equal(self._X_BaseCamera, self.scenario.camera.X_BaseCamera()):
            self.rgbd_sensor.SetX_PB(self.rgbd_sensor.GetMyMutableContextFromRoot(self.context),
                                     RigidTransform(self._X_BaseCamera))
        q = self.plant.GetPositions(self.plant_context, self.panda)
        q[:7] = self.dynamics.home_q
        q[7:] = FINGER_MAX_M
        self.plant.SetPositions(self.plant_context, self.panda, q)
        self.command.hold(self.dynamics.home_q)
        self.command.set_finger(FINGER_MAX_M, 0.0, FINGER_MAX_M)
        self.arm.reset()
        self.camera.reset(seed)
        if self.task is not None and self.task.monitors_steps():
            self.simulator.set_monitor(self._monitor)
        self.simulator.Initialize()
        if self.task is not None:
            variations = self.task.variations()
            if variation is None:
                # Its own stream: the layout for a seed must not depend on whether the variation was given.
                variation = int(np.random.default_rng(None if seed is None else [seed, 1]).integers(len(variations)))
            if not 0 <= variation < len(variations):
                raise ConfigError(f"task {self.task.name} has variations 0..{len(variations) - 1}, got {variation}")
            self.variation = variations[variation]
            self.task.reset(self, self.variation, self.rng)

    def _monitor(self, root_context):
        self.task.on_step(self)
        from pydrake.systems.framework import EventStatus

        return EventStatus.DidNothing()

    def set_variation(self, variation) -> None:
        """Switch the goal mid-episode (goal-change protocol)."""
        self.variation = variation

    def task_success(self) -> bool:
        if self.task is None:
            raise ConfigError("this station has no task; build it with task=NAME")
        return bool(self.task.success(self, self.variation))

    def expert_keyframes(self):
        return self.task.expert(self, self.variation)

    def observe(self) -> Observation:
        return self.observation_of(self.camera.capture(), self.arm.get_state())

    def observation_of(self, frame, arm_state) -> Observation:
        """What the station reports for a frame it rendered and the arm's state then."""
        # Outside the sim domain the reported pose carries the domain's calibration error.
        return Observation.from_parts(frame, arm_state, self.domain.reported_camera_pose(self.X_BaseCamera),
                                      self.domain.calibration_ref)

    @property
    def X_BaseCamera(self) -> np.ndarray:
        """The camera's true pose this episode (the ground truth calibration is scored against)."""
        return self._X_BaseCamera

    @property
    def time(self) -> float:
        return self.context.get_time()

    def advance(self, duration_s: float) -> None:
        """Simulate `duration_s` on. When the contact solver diverges (a hand driven hard into the
        scene, collision checks off, can do it) the plant is put back as it was and the arm holds
        there: a `SimulationDivergedError`, which the robot loop treats as an arm error, and the
        station stays usable (it can render, and reset) instead of holding NaN poses."""
        t = self.context.get_time()
        q, v = self.plant.GetPositions(self.plant_context).copy(), self.plant.GetVelocities(self.plant_context).copy()
        try:
            self.simulator.AdvanceTo(t + duration_s)
        except RuntimeError as e:
            if "non-finite" not in str(e):
                raise
            self.context.SetTime(t)
            self.plant.SetPositions(self.plant_context, q)
            self.plant.SetVelocities(self.plant_context, np.zeros_like(v))
            self.command.hold(q[self._arm_q_indices])
            self.simulator.Initialize()
            raise SimulationDivergedError(f"the twin's physics diverged within {duration_s:.2f} s of t = {t:.2f} s "
                                          f"(Drake: {str(e).split('. ')[0]}); the motion was undone") from None

    # -- ground truth helpers for tasks and tests -----------------------------------------------
    def body_pose(self, name: str) -> np.ndarray:
        try:
            body = self.plant.GetBodyByName(name)
        except RuntimeError:
            names = [self.plant.get_body(i).name() for i in range(self.plant.num_bodies())]
            raise ConfigError(f"no body named {name!r}; {closest_names(name, names)}") from None
        return self.plant.EvalBodyPoseInWorld(self.plant_context, body).GetAsMatrix4()

    def set_body_pose(self, name: str, X: np.ndarray) -> None:
        body = self.plant.GetBodyByName(name)
        self.plant.SetFreeBodyPose(self.plant_context, body, RigidTransform(X))
        self.plant.SetFreeBodySpatialVelocity(self.plant_context, body, SpatialVelocity(np.zeros(6)))

    def joint_position(self, name: str) -> float:
        return float(self.plant.GetJointByName(name).GetOnePosition(self.plant_context))

    def set_joint_position(self, name: str, value: float) -> None:
        self.plant.GetJointByName(name).set_translation(self.plant_context, value)

    def arm_q(self) -> np.ndarray:
        return self.plant.GetPositions(self.plant_context)[self._arm_q_indices]

    def finger_width(self) -> float:
        # Contact can push the fingers a hair past their limits; widths are never negative.
        return max(0.0, float(np.sum(self.plant.GetPositions(self.plant_context)[self._finger_q_indices])))

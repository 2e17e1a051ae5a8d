"""The station's scenario: one typed config that *is* the YAML schema (Drake hardware_sim style)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from pydrake.multibody.plant import MultibodyPlantConfig

from racer_real.config import load_yaml_file
from racer_real.contracts import SceneBounds
from racer_real.errors import ConfigError
from racer_real.station.d455 import D455Config
from racer_real.station.domain import DomainConfig, with_domain
from racer_real.station.panda import REPO_ROOT

DEFAULT_SCENARIO = REPO_ROOT / "station" / "default.yaml"


@dataclasses.dataclass(frozen=True, kw_only=True)
class CameraScenario:
    """The static front D455: its pose in the base frame and its sensor model."""

    xyz: tuple[float, float, float] = (1.30, 0.0, 0.58)  # metres, camera origin in the base frame
    rpy_deg: tuple[float, float, float] = (-114.0, 0.0, 90.0)  # Drake RollPitchYaw of the OpenCV camera frame
    serial: str = "sim-d455"
    d455: D455Config = D455Config()
    near_clip_m: float = 0.05
    far_clip_m: float = 10.0

    def X_BaseCamera(self) -> np.ndarray:
        from pydrake.math import RigidTransform, RollPitchYaw

        return RigidTransform(RollPitchYaw(np.radians(self.rpy_deg)), np.array(self.xyz)).GetAsMatrix4()


@dataclasses.dataclass(frozen=True, kw_only=True)
class ArmScenario:
    """The simulated arm's controller and motion limits."""

    # In-plant PD per actuator (7 arm joints, then the finger). The arm model has gravity off: the
    # real Panda compensates gravity internally, so the PD only tracks.
    kp: tuple[float, ...] = (1200.0, 1200.0, 1200.0, 1200.0, 500.0, 500.0, 250.0)
    kd: tuple[float, ...] = (90.0, 90.0, 90.0, 90.0, 35.0, 35.0, 20.0)
    finger_kp: float = 2000.0  # saturates at the finger's 20 N effort limit for grasp forces
    finger_kd: float = 15.0
    finger_speed_m_s: float = 0.1  # how fast the commanded finger position ramps
    # Fractions of the Panda's joint limits (franky's relative dynamics factor plays this role on hardware).
    velocity_scale: float = 0.35
    acceleration_scale: float = 0.25
    jerk_scale: float = 0.1
    cartesian_step_m: float = 0.02  # resolution of straight-line EE paths (one IK per step)
    position_tolerance_m: float = 0.01  # a motion "reached" its waypoint within these
    rotation_tolerance_deg: float = 3.0
    settle_s: float = 0.15  # simulated time after a motion ends before the next command
    gripper_s: float = 0.6  # simulated time given to open or close the gripper
    safe_height_m: float = 0.30  # lift height of collision-avoiding detours (base frame z)

    def __post_init__(self):
        if len(self.kp) != 7 or len(self.kd) != 7:
            raise ConfigError(f"arm.kp and arm.kd need 7 values each, got {len(self.kp)} and {len(self.kd)}")
        for name in ("velocity_scale", "acceleration_scale", "jerk_scale"):
            if not 0 < getattr(self, name) <= 1:
                raise ConfigError(f"arm.{name} must lie in (0, 1], got {getattr(self, name)}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Scenario:
    """Everything that defines the twin: physics, arm, camera, workspace and the random seed."""

    random_seed: int = 0
    plant: MultibodyPlantConfig = dataclasses.field(default_factory=lambda: MultibodyPlantConfig(
        time_step=0.004, discrete_contact_approximation="sap", contact_model="point"))
    arm: ArmScenario = ArmScenario()
    camera: CameraScenario = CameraScenario()
    bounds: SceneBounds = SceneBounds()
    table_size_m: tuple[float, float, float] = (1.4, 1.6, 0.05)
    table_center_xy_m: tuple[float, float] = (0.45, 0.0)  # table top is z = 0 in the base frame
    table_rgba: tuple[float, float, float, float] = (0.62, 0.50, 0.38, 1.0)
    friction: float = 1.0  # Coulomb friction of pads, objects and table
    meshcat: bool = False
    domain: DomainConfig = DomainConfig()  # the clean sim by default; `load_scenario(domain="real")` shifts it


def load_scenario(path: str | Path | None = None, camera_pose: tuple[float, ...] | None = None,
                  overrides: dict | None = None, domain: str | None = None) -> Scenario:
    """Load a scenario YAML (the shipped default when `path` is None).

    `camera_pose` is the command line's `--camera-pose X Y Z ROLL PITCH YAW` (metres, degrees).
    `domain` ("sim" or "real", see `station/domain.py`) replaces the YAML's domain with that preset.
    """
    overrides = dict(overrides or {})
    if camera_pose is not None:
        if len(camera_pose) != 6:
            raise ConfigError(f"--camera-pose needs 6 numbers X Y Z ROLL PITCH YAW, got {len(camera_pose)}")
        overrides.setdefault("camera", {})
        overrides["camera"] = {**overrides["camera"], "xyz": list(camera_pose[:3]), "rpy_deg": list(camera_pose[3:])}
    scenario = load_yaml_file(Scenario, path or DEFAULT_SCENARIO, overrides)
    return scenario if domain is None else with_domain(scenario, domain)

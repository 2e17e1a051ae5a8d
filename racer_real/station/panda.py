"""The Panda arm + hand as a Drake model: pybullet_data's geometry, the real Panda's dynamics.

pybullet_data ships `franka_panda/panda.urdf` with meshes that parse offline, but its inertias are
placeholders (0.1 kg m^2, which makes SAP diverge at high gains) and it has no transmissions. We
rewrite the URDF in memory with the link parameters from `station/panda_dynamics.yaml`, add
actuators with the real rotor inertias and gear ratio (their reflected inertia is what keeps a
stiff PD stable), and replace the finger meshes' collision geometry by box pads: mesh fingers make
single point contacts that let grasped objects spin.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import yaml

from racer_real.errors import ConfigError

REPO_ROOT = Path(__file__).resolve().parents[2]
PANDA_DYNAMICS_YAML = REPO_ROOT / "station" / "panda_dynamics.yaml"
ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINT = "panda_finger_joint1"  # joint2 mimics it (a coupler constraint under SAP)
FLANGE_BODY = "panda_link8"
HAND_BODY = "panda_hand"
FINGER_BODIES = ("panda_leftfinger", "panda_rightfinger")
# libfranka's default F_T_EE for the Franka Hand: the TCP between the fingertips.
EE_OFFSET_M = 0.1034
EE_YAW_RAD = -np.pi / 4
FINGER_MAX_M = 0.04  # per finger; 0.08 m opening
# Pads on the fingers' inner faces: (x, thickness y, height z) and the centre height in the finger frame.
PAD_SIZE_M = (0.02, 0.008, 0.02)
PAD_CENTER_Z_M = 0.044
PAD_FRICTION = 1.0


@dataclasses.dataclass(frozen=True, kw_only=True)
class PandaDynamics:
    """The real Panda's parameters, loaded from panda_dynamics.yaml (SI units)."""

    links: dict
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    effort: np.ndarray
    gear_ratio: float
    rotor_inertia: np.ndarray
    home_q: np.ndarray
    cartesian_limits: dict

    @classmethod
    def load(cls, path: Path = PANDA_DYNAMICS_YAML) -> "PandaDynamics":
        if not path.is_file():
            raise ConfigError(f"Panda dynamics file {path} is missing; it ships in the repository's station/ folder")
        data = yaml.safe_load(path.read_text())
        j = data["joints"]
        return cls(links=data["links"], lower=np.array(j["lower"]), upper=np.array(j["upper"]),
                   velocity=np.array(j["velocity"]), acceleration=np.array(j["acceleration"]),
                   jerk=np.array(j["jerk"]), effort=np.array(j["effort"]), gear_ratio=float(j["gear_ratio"]),
                   rotor_inertia=np.array(j["rotor_inertia"]), home_q=np.array(data["home_q"]),
                   cartesian_limits=data["cartesian_limits"])


def pybullet_panda_dir() -> Path:
    try:
        import pybullet_data
    except ImportError:
        raise ConfigError("the Panda meshes come from the pybullet wheel: pip install pybullet") from None
    path = Path(pybullet_data.getDataPath()) / "franka_panda"
    if not (path / "panda.urdf").is_file():
        raise ConfigError(f"{path}/panda.urdf not found: reinstall pybullet (pip install --force-reinstall pybullet)")
    return path


def _set_inertial(link: ET.Element, params: dict) -> None:
    for old in link.findall("inertial"):
        link.remove(old)
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", xyz=" ".join(map(str, params["com"])), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=str(params["mass"]))
    ixx, iyy, izz, ixy, ixz, iyz = params["inertia"]
    ET.SubElement(inertial, "inertia", ixx=str(ixx), iyy=str(iyy), izz=str(izz), ixy=str(ixy), ixz=str(ixz),
                  iyz=str(iyz))


def _box_pad(link: ET.Element, y_sign: float) -> None:
    """A pad whose inner face is the finger frame's y = 0 plane, so that the gripper width 2q is
    the distance between the pads, as libfranka reports it."""
    for old in link.findall("collision"):
        link.remove(old)
    collision = ET.SubElement(link, "collision", name=f"{link.get('name')}_pad")
    center_y = y_sign * PAD_SIZE_M[1] / 2
    ET.SubElement(collision, "origin", xyz=f"0 {center_y} {PAD_CENTER_Z_M}", rpy="0 0 0")
    geometry = ET.SubElement(collision, "geometry")
    ET.SubElement(geometry, "box", size=" ".join(map(str, PAD_SIZE_M)))
    props = ET.SubElement(collision, "drake:proximity_properties")
    ET.SubElement(props, "drake:mu_dynamic", value=str(PAD_FRICTION))
    ET.SubElement(props, "drake:mu_static", value=str(PAD_FRICTION))


def _not_a_missing_material(record: logging.LogRecord) -> bool:
    return "Material file [" not in record.getMessage()


@contextlib.contextmanager
def missing_materials_unlogged():
    """While the renderer takes in the Panda: two of pybullet_data's meshes (link0.obj, link7.stl.obj)
    name .mtl files it does not ship, and Drake warns about each in four lines per station built, a
    page of noise in every command; they render in the default material, as intended."""
    drake = logging.getLogger("drake")
    drake.addFilter(_not_a_missing_material)
    try:
        yield
    finally:
        drake.removeFilter(_not_a_missing_material)


def panda_urdf_text(dynamics: PandaDynamics, with_arm_collision: bool = True) -> str:
    """The pybullet Panda URDF with real dynamics, absolute mesh paths, actuators and pad fingers."""
    folder = pybullet_panda_dir()
    root = ET.fromstring((folder / "panda.urdf").read_text())
    for mesh in root.iter("mesh"):
        mesh.set("filename", "file://" + str(folder / mesh.get("filename").removeprefix("package://")))
    for unsupported in ("safety_controller", "contact"):  # pybullet-only tags Drake warns about
        for parent in root.iter():
            for child in parent.findall(unsupported):
                parent.remove(child)
    for visual in root.iter("visual"):  # the meshes carry their own materials; Drake warns on both
        for material in visual.findall("material"):
            visual.remove(material)
    for link in root.findall("link"):
        name = link.get("name")
        if name in dynamics.links:
            _set_inertial(link, dynamics.links[name])
        elif name == "panda_link8":  # the flange: a massless frame welded to link7
            _set_inertial(link, {"mass": 0.0, "com": [0, 0, 0], "inertia": [0, 0, 0, 0, 0, 0]})
        elif name == "panda_grasptarget":
            root.remove(link)  # the TCP is a Drake frame at X_FlangeEE() instead
        if name in FINGER_BODIES:
            _box_pad(link, 1.0 if name == "panda_leftfinger" else -1.0)
        elif not with_arm_collision:
            for collision in link.findall("collision"):
                link.remove(collision)
    for joint in root.findall("joint"):
        if joint.get("name") == "panda_grasptarget_hand":
            root.remove(joint)
    # Joint limits from Franka's specification rather than the URDF's looser ones.
    for i, name in enumerate(ARM_JOINTS):
        limit = root.find(f"joint[@name='{name}']/limit")
        limit.set("lower", str(dynamics.lower[i]))
        limit.set("upper", str(dynamics.upper[i]))
        limit.set("velocity", str(dynamics.velocity[i]))
        limit.set("effort", str(dynamics.effort[i]))
    for i, name in enumerate(ARM_JOINTS + (FINGER_JOINT,)):
        transmission = ET.SubElement(root, "transmission", name=f"{name}_tr")
        ET.SubElement(transmission, "type").text = "transmission_interface/SimpleTransmission"
        ET.SubElement(ET.SubElement(transmission, "joint", name=name), "hardwareInterface").text = "EffortJointInterface"
        actuator = ET.SubElement(transmission, "actuator", name=f"{name}_motor")
        if i < len(ARM_JOINTS):
            ET.SubElement(actuator, "drake:rotor_inertia", value=str(dynamics.rotor_inertia[i]))
            ET.SubElement(actuator, "drake:gear_ratio", value=str(dynamics.gear_ratio))
    ET.register_namespace("drake", "http://drake.mit.edu")
    text = ET.tostring(root, encoding="unicode")
    return text.replace("<robot ", '<robot xmlns:drake="http://drake.mit.edu" ', 1)


def X_FlangeEE() -> np.ndarray:
    """The TCP in the flange (panda_link8) frame: libfranka's default for the Franka Hand."""
    c, s = np.cos(EE_YAW_RAD), np.sin(EE_YAW_RAD)
    X = np.eye(4)
    X[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    X[2, 3] = EE_OFFSET_M
    return X

"""A three-drawer cabinet: open the named drawer (paper's real task 1) or close it (unseen task).

The cabinet is a heavy free body resting on the table (so its pose can be randomised per
episode) on the robot's left, its front turned towards the front camera; each drawer slides on a
damped prismatic joint. Handles are vertical bars, so the gripper closes horizontally around
them and the hand never reaches below the table even for the bottom drawer.
"""

from __future__ import annotations

import numpy as np

from racer_real.contracts import Waypoint
from racer_real.tasks.base import GoalChange, SceneObject, Task, Variation
from racer_real.tasks.scene import link_xml, model_sdf, pose_xyz_yaw

DRAWERS = ("bottom", "middle", "top")
DEPTH_M, WIDTH_M, HEIGHT_M, WALL_M = 0.26, 0.32, 0.34, 0.02
LEVEL_M = 0.10  # height of each drawer opening
FRONT_M = 0.02  # drawer front panel thickness
HANDLE_OUT_M = 0.035  # handle bar distance in front of the panel
TRAVEL_M = 0.22
OPEN_SUCCESS_M = 0.12
CLOSED_SUCCESS_M = 0.02
PULL_M = 0.155
HANDLE_PITCH_RAD = np.radians(40.0)
CABINET_COLOR, FRONT_COLORS = "white", {"bottom": "blue", "middle": "green", "top": "red"}


def _drawer_center_z(i: int) -> float:
    return WALL_M + LEVEL_M * i + LEVEL_M / 2


def cabinet_sdf() -> str:
    d, w, h, t = DEPTH_M, WIDTH_M, HEIGHT_M, WALL_M
    parts = [
        ("box", (t, w, h), (d / 2 - t / 2, 0, h / 2, 0, 0, 0), CABINET_COLOR),  # back
        ("box", (d, t, h), (0, w / 2 - t / 2, h / 2, 0, 0, 0), CABINET_COLOR),  # sides
        ("box", (d, t, h), (0, -w / 2 + t / 2, h / 2, 0, 0, 0), CABINET_COLOR),
        ("box", (d, w, t), (0, 0, t / 2, 0, 0, 0), CABINET_COLOR),  # bottom
        ("box", (d, w, t), (0, 0, h - t / 2, 0, 0, 0), CABINET_COLOR),  # top
    ]
    for i in (1, 2):  # dividers between the drawer openings
        parts.append(("box", (d - t, w - 2 * t, 0.008), (0, 0, WALL_M + LEVEL_M * i, 0, 0, 0), CABINET_COLOR))
    links = [link_xml("cabinet", parts, 15.0, inertia_box=(d, w, h), com=(0, 0, h / 2))]
    joints = []
    for i, name in enumerate(DRAWERS):
        z = _drawer_center_z(i)
        front_x = -d / 2 - FRONT_M / 2
        bar_x = -d / 2 - FRONT_M - HANDLE_OUT_M
        color = FRONT_COLORS[name]
        drawer = [
            ("box", (FRONT_M, w - 2 * t - 0.01, LEVEL_M - 0.02), (front_x, 0, z, 0, 0, 0), color),
            ("box", (0.012, 0.012, 0.07), (bar_x, 0, z, 0, 0, 0), "grey"),  # the handle bar
            ("box", (HANDLE_OUT_M, 0.01, 0.01), (bar_x + HANDLE_OUT_M / 2, 0, z + 0.03, 0, 0, 0), "grey"),
            ("box", (HANDLE_OUT_M, 0.01, 0.01), (bar_x + HANDLE_OUT_M / 2, 0, z - 0.03, 0, 0, 0), "grey"),
            ("box", (d - 2 * t, w - 2 * t - 0.02, 0.01), (0, 0, z - LEVEL_M / 2 + 0.012, 0, 0, 0), color),
        ]
        links.append(link_xml(f"drawer_{name}", drawer, 0.8))
        joints.append(
            f'<joint name="drawer_{name}_joint" type="prismatic"><parent>cabinet</parent><child>drawer_{name}</child>'
            f'<axis><xyz expressed_in="__model__">-1 0 0</xyz><limit><lower>0</lower><upper>{TRAVEL_M}</upper>'
            "</limit><dynamics><damping>3.0</damping></dynamics></axis></joint>")
    return model_sdf("cabinet", links, joints)


def handle_grasp_pose(X_cabinet: np.ndarray, i: int, opening_m: float) -> np.ndarray:
    """TCP pose around drawer i's handle: fingers closing along the cabinet's y around the vertical
    bar, approaching into the cabinet pitched down by HANDLE_PITCH_RAD (a level approach at these
    heights needs contorted Panda configurations; pitched, the wrist stays in its usual range)."""
    p_handle = np.array([-DEPTH_M / 2 - FRONT_M - HANDLE_OUT_M - opening_m, 0.0, _drawer_center_z(i), 1.0])
    R_cab = X_cabinet[:3, :3]
    X = np.eye(4)
    X[:3, 2] = np.cos(HANDLE_PITCH_RAD) * R_cab[:, 0] - np.sin(HANDLE_PITCH_RAD) * R_cab[:, 2]
    X[:3, 1] = R_cab[:, 1]
    X[:3, 0] = np.cross(X[:3, 1], X[:3, 2])
    X[:3, 3] = (X_cabinet @ p_handle)[:3]
    return X


def _offset(X: np.ndarray, along_m: float) -> np.ndarray:
    """Move a TCP pose along its own approach axis (negative = back out)."""
    X = X.copy()
    X[:3, 3] += along_m * X[:3, 2]
    return X


def _slide(X: np.ndarray, X_cabinet: np.ndarray, out_m: float) -> np.ndarray:
    """Move a TCP pose along the drawers' opening direction (the cabinet's -x)."""
    X = X.copy()
    X[:3, 3] -= out_m * X_cabinet[:3, 0]
    return X


class _CabinetTask(Task):
    def variations(self) -> list[Variation]:
        verb = self.verb
        return [Variation(task=self.name, index=i, goal=f"{verb} the {name} drawer", target=(name,))
                for i, name in enumerate(DRAWERS)]

    def add_to_plant(self, plant, parser) -> None:
        parser.AddModelsFromString(cabinet_sdf(), "sdf")

    def _place_cabinet(self, station, rng) -> None:
        # On the robot's left, its front (the cabinet's -x side) facing the robot's midline and turned
        # 15-35 degrees towards the front camera, so that the camera sees the drawer fronts and the
        # arm reaches the handles sideways.
        toward_camera = rng.uniform(np.radians(15), np.radians(35))
        X = pose_xyz_yaw(rng.uniform(0.42, 0.50), rng.uniform(0.40, 0.46), 0.0005, np.pi / 2 + toward_camera)
        station.set_body_pose("cabinet", X)

    def opening(self, station, name: str) -> float:
        return station.joint_position(f"drawer_{name}_joint")

    def scene_objects(self, station) -> list[SceneObject]:
        X = station.body_pose("cabinet")
        objects = [SceneObject(name="cabinet", colour=CABINET_COLOR, shape="cabinet", position=tuple(X[:3, 3].round(3)))]
        for i, name in enumerate(DRAWERS):
            p = handle_grasp_pose(X, i, self.opening(station, name))[:3, 3]
            objects.append(SceneObject(name=f"{name} drawer", colour=FRONT_COLORS[name], shape="drawer handle",
                                       position=tuple(p.round(3))))
        return objects

    def goal_change(self, variation, rng) -> GoalChange:
        others = [v for v in self.variations() if v.target != variation.target]
        new = others[int(rng.integers(len(others)))]
        return GoalChange(original=variation, new=new, after_keyframe=1,
                          utterance=f"No, I changed my mind, {new.goal} instead.")


class OpenDrawer(_CabinetTask):
    name = "open_drawer"
    description = "open the named drawer of the cabinet"
    verb = "open"

    def reset(self, station, variation, rng) -> None:
        self._place_cabinet(station, rng)
        for name in DRAWERS:
            station.set_joint_position(f"drawer_{name}_joint", rng.uniform(0.0, 0.01))
        station.advance(0.3)

    def success(self, station, variation) -> bool:
        return self.opening(station, variation.target[0]) > OPEN_SUCCESS_M

    def expert(self, station, variation) -> list[Waypoint]:
        name = variation.target[0]
        i = DRAWERS.index(name)
        X_cab = station.body_pose("cabinet")
        X_grasp = handle_grasp_pose(X_cab, i, self.opening(station, name))
        X_pulled = _slide(X_grasp, X_cab, PULL_M - self.opening(station, name))
        return [
            Waypoint.from_pose(_offset(X_grasp, -0.10), gripper_open=True, ignore_collision=False),
            Waypoint.from_pose(X_grasp, gripper_open=False, ignore_collision=True),
            Waypoint.from_pose(X_pulled, gripper_open=True, ignore_collision=True),
            Waypoint.from_pose(_offset(X_pulled, -0.05), gripper_open=True, ignore_collision=True),
        ]


class CloseDrawer(_CabinetTask):
    name = "close_drawer"
    description = "push the named open drawer closed"
    verb = "close"

    def reset(self, station, variation, rng) -> None:
        self._place_cabinet(station, rng)
        for name in DRAWERS:
            start = rng.uniform(0.10, 0.15) if name == variation.target[0] else rng.uniform(0.0, 0.01)
            station.set_joint_position(f"drawer_{name}_joint", start)
        station.advance(0.3)

    def success(self, station, variation) -> bool:
        return self.opening(station, variation.target[0]) < CLOSED_SUCCESS_M

    def expert(self, station, variation) -> list[Waypoint]:
        name = variation.target[0]
        i = DRAWERS.index(name)
        X_cab = station.body_pose("cabinet")
        # Push on the front panel beside the handle with closed fingers, in to the closed position.
        X_touch = handle_grasp_pose(X_cab, i, self.opening(station, name))
        X_touch[:3, 3] += X_cab[:3, 1] * 0.08 + X_cab[:3, 0] * (HANDLE_OUT_M - 0.012)
        X_closed = _slide(X_touch, X_cab, -(self.opening(station, name) + 0.005))
        return [
            Waypoint.from_pose(_offset(X_touch, -0.10), gripper_open=False, ignore_collision=False),
            Waypoint.from_pose(X_touch, gripper_open=False, ignore_collision=True),
            Waypoint.from_pose(X_closed, gripper_open=False, ignore_collision=True),
            Waypoint.from_pose(_offset(X_closed, -0.10), gripper_open=False, ignore_collision=True),
        ]


"""Pick and place fruits: put the named fruit into the named container (the paper's real task 2)."""

from __future__ import annotations

import itertools

import numpy as np

from racer_real.contracts import Waypoint
from racer_real.tasks.base import SceneObject, Task, Variation
from racer_real.tasks.scene import FOOT_PROUD_M, link_xml, model_sdf, open_box_parts, pose_xyz_yaw, rigid_object_sdf
from racer_real.tasks.grasping import HALF_TURN, ROUND, closest_yaw, grasp_keyframes, place_keyframes

# name -> (shape, dims, colour, mass kg); sizes of real fruit, graspable by the 8 cm Franka hand.
FRUITS = {
    "apple": ("sphere", (0.032,), "red", 0.15),
    "lemon": ("ellipsoid", (0.036, 0.026, 0.026), "yellow", 0.10),
    "banana": ("capsule", (0.018, 0.10), "yellow", 0.12),
}
CONTAINERS = {  # name -> (colour, inner size, wall height)
    "blue bowl": ("blue", (0.15, 0.15), 0.04),
    "green tray": ("green", (0.17, 0.13), 0.03),
}
WALL_M = 0.01


class PickAndPlaceFruit(Task):
    name = "pick_and_place_fruit"
    description = "pick up the named fruit and put it in the named container"

    def variations(self) -> list[Variation]:
        return [Variation(task=self.name, index=i, goal=f"put the {fruit} in the {container}", target=(fruit, container))
                for i, (fruit, container) in enumerate(itertools.product(FRUITS, CONTAINERS))]

    def add_to_plant(self, plant, parser) -> None:
        for name, (shape, dims, color, mass) in FRUITS.items():
            parser.AddModelsFromString(rigid_object_sdf(name, shape, dims, color, mass), "sdf")
        for name, (color, inner, height) in CONTAINERS.items():
            link = link_xml(name.replace(" ", "_"), open_box_parts(inner, height, WALL_M, color), 0.3)
            parser.AddModelsFromString(model_sdf(name.replace(" ", "_"), [link]), "sdf")

    def _rest_height(self, fruit: str) -> float:
        shape, dims, _, _ = FRUITS[fruit]
        round_fruit = shape in ("sphere", "ellipsoid")
        return dims[-1] + (FOOT_PROUD_M if round_fruit else 0.0) if shape != "capsule" else dims[0]

    def reset(self, station, variation, rng) -> None:
        # Containers on the robot's left/right at random depth; fruits spread in front of the robot.
        sides = rng.permutation([-1.0, 1.0])
        for side, name in zip(sides, CONTAINERS):
            x, y = rng.uniform(0.52, 0.60), side * rng.uniform(0.24, 0.28)
            station.set_body_pose(name.replace(" ", "_"), pose_xyz_yaw(x, y, 0.0005, rng.uniform(-0.2, 0.2)))
        slots = rng.permutation([-0.11, 0.0, 0.11])
        for slot, fruit in zip(slots, FRUITS):
            shape = FRUITS[fruit][0]
            x, y = rng.uniform(0.36, 0.44), slot + rng.uniform(-0.012, 0.012)
            # The 14 cm banana lies roughly along x so that it never overlaps its neighbours' slots.
            yaw = rng.uniform(-0.5, 0.5) if shape == "capsule" else rng.uniform(-np.pi, np.pi)
            X = pose_xyz_yaw(x, y, self._rest_height(fruit) + 0.001, yaw)
            if shape == "capsule":  # lie the banana down: its axis along the yawed x
                X[:3, :3] = X[:3, :3] @ np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]])
            station.set_body_pose(fruit, X)
        station.advance(0.3)  # let everything settle on the table

    def _in_container(self, station, fruit: str, container: str) -> bool:
        _, inner, height = CONTAINERS[container]
        X_c = station.body_pose(container.replace(" ", "_"))
        p = np.linalg.inv(X_c) @ np.r_[station.body_pose(fruit)[:3, 3], 1.0]
        return bool(abs(p[0]) < inner[0] / 2 and abs(p[1]) < inner[1] / 2 and p[2] < height + 0.02)

    def success(self, station, variation) -> bool:
        fruit, container = variation.target
        return self._in_container(station, fruit, container) and station.arm.get_state().gripper_open

    def loose_items(self, variation) -> tuple[str, ...]:
        return (variation.target[0],)

    def expert(self, station, variation) -> list[Waypoint]:
        fruit, container = variation.target
        X_fruit = station.body_pose(fruit)
        shape = FRUITS[fruit][0]
        # Close across the fruit's narrow axis: the long axis is the body x for banana and lemon; the
        # round apple's body yaw is invisible.
        long_axis = X_fruit[:3, 2] if shape == "capsule" else X_fruit[:3, 0]
        yaw = closest_yaw(np.arctan2(long_axis[1], long_axis[0]), ROUND if shape == "sphere" else HALF_TURN)
        grasp_z = max(self._rest_height(fruit), 0.018)
        keyframes = grasp_keyframes(X_fruit[:3, 3] * [1, 1, 0] + [0, 0, grasp_z], yaw)
        X_c = station.body_pose(container.replace(" ", "_"))
        _, _, height = CONTAINERS[container]
        keyframes += place_keyframes(X_c[:3, 3] + [0, 0, height + grasp_z + 0.02], yaw)
        return keyframes

    def scene_objects(self, station) -> list[SceneObject]:
        objects = []
        for name, (shape, _, color, _) in FRUITS.items():
            objects.append(SceneObject(name=name, colour=color, shape=shape,
                                       position=tuple(station.body_pose(name)[:3, 3].round(3))))
        for name, (color, _, _) in CONTAINERS.items():
            objects.append(SceneObject(name=name, colour=color, shape="container",
                                       position=tuple(station.body_pose(name.replace(" ", "_"))[:3, 3].round(3))))
        return objects

"""Put item on shelf: move the named item onto the named shelf level (the paper's real task 4).

Geometry, chosen so the Panda does it reliably with real contact: a tiered shelf (three steps,
bottom, middle and top, rising sideways) rather than a bookcase. A bookcase's lower levels can
only be loaded from the side with a horizontal hand, and the Panda holds its hand horizontal
near the table only close to its joint limits (joint 5 or 6 at a stop, IK branch flips while
carrying); measured here, that failed about one episode in ten. On the tiers every level is open
from above, so the item is grasped and set down top-down, the Panda's best-conditioned motion,
and the levels still differ in height by 8 cm, which the actor has to see in the point cloud.

The shelf is a heavy free body resting on the table (its pose, and which way it rises, are
randomised per episode); the items stand upright on either side of it. Items are
grasped near their top so that the centre of mass hangs below the finger pads' contact points
(point contacts are a pivot without torsional friction).
"""

from __future__ import annotations

import itertools

import numpy as np

from racer_real.contracts import Waypoint
from racer_real.tasks.base import GoalChange, SceneObject, Task, Variation
from racer_real.tasks.grasping import APPROACH_M, HALF_TURN, QUARTER_TURN, ROUND, closest_yaw, lift
from racer_real.tasks.scene import contact_spheres_xml, link_xml, model_sdf, pose_xyz_yaw, rigid_object_sdf, \
    top_down_grasp

LEVELS = ("bottom", "middle", "top")
TIER_TOPS_M = (0.02, 0.10, 0.18)  # top surface of each level, shelf frame
TIER_WIDTH_M, SHELF_DEPTH_M = 0.10, 0.16  # each tier along the shelf's y; depth along its x
SHELF_KG = 8.0
TIER_COLORS = ("white", "grey", "white")
# name -> (shape, dims, colour, mass kg); upright, 8 cm tall, narrower than the 8 cm gripper.
ITEMS = {
    "juice box": ("box", (0.05, 0.05, 0.08), "orange", 0.12),
    "soup can": ("cylinder", (0.026, 0.08), "red", 0.15),
}
ITEM_HEIGHT_M = 0.08
GRASP_BELOW_TOP_M = 0.015  # TCP depth below the item's top when grasped
PLACE_GAP_M = 0.006  # the item is released this far above the level
CARRY_CLEAR_M = 0.05  # the carried item's bottom passes this far above the top level
UPRIGHT_TOLERANCE_DEG = 30.0  # a placed item must stand: its axis within this of the vertical


def _body(item: str) -> str:
    return item.replace(" ", "_")


def _tier_y(i: int) -> float:
    return (i - 1) * TIER_WIDTH_M


def shelf_sdf() -> str:
    """Three solid steps side by side along the shelf's y, bottom (i = 0) at -y."""
    parts, spheres = [], []
    for i, top in enumerate(TIER_TOPS_M):
        dims = (SHELF_DEPTH_M, TIER_WIDTH_M, top)
        parts.append(("box", dims, (0, _tier_y(i), top / 2, 0, 0, 0), TIER_COLORS[i]))
        spheres.append(contact_spheres_xml(f"shelf_tier{i}", "box", dims, offset=(0, _tier_y(i), top / 2)))
    # Box-on-table point contact is one point pair per box; corner spheres keep the steps level.
    return model_sdf("shelf", [link_xml("shelf", parts, SHELF_KG, inertia_box=(SHELF_DEPTH_M, 3 * TIER_WIDTH_M, 0.1),
                                        com=(0, 0, 0.05), extra_collision_xml="".join(spheres))])


def _grasp_yaw(item: str, X_item: np.ndarray) -> float:
    """Across two faces of the square juice box (a quarter turn looks the same); the round soup can
    at the home yaw (its body yaw is invisible)."""
    shape, dims = ITEMS[item][:2]
    period = ROUND if shape == "cylinder" else QUARTER_TURN if np.isclose(dims[0], dims[1]) else HALF_TURN
    return closest_yaw(np.arctan2(X_item[1, 0], X_item[0, 0]), period)


class PutItemOnShelf(Task):
    name = "put_item_on_shelf"
    description = "put the named item on the named level of the shelf"

    def variations(self) -> list[Variation]:
        return [Variation(task=self.name, index=i, goal=f"put the {item} on the {level} shelf", target=(item, level))
                for i, (item, level) in enumerate(itertools.product(ITEMS, LEVELS))]

    def add_to_plant(self, plant, parser) -> None:
        parser.AddModelsFromString(shelf_sdf(), "sdf")
        for item, (shape, dims, color, mass) in ITEMS.items():
            parser.AddModelsFromString(rigid_object_sdf(_body(item), shape, dims, color, mass, contact_spheres=True),
                                       "sdf")

    def reset(self, station, variation, rng) -> None:
        # A yaw near 0 or pi: the shelf rises to the robot's left or right.
        yaw = rng.choice([0.0, np.pi]) + rng.uniform(-0.2, 0.2)
        station.set_body_pose("shelf", pose_xyz_yaw(rng.uniform(0.58, 0.64), rng.uniform(-0.06, 0.06), 0.0005, yaw))
        # One item on each side of the shelf (in front of it they would hide behind it from the camera).
        slots = rng.permutation([-0.28, 0.28])
        for item, slot in zip(ITEMS, slots):
            station.set_body_pose(_body(item), pose_xyz_yaw(rng.uniform(0.42, 0.54), slot + rng.uniform(-0.02, 0.02),
                                                            ITEM_HEIGHT_M / 2 + 0.001, rng.uniform(-np.pi, np.pi)))
        station.advance(0.3)

    # -- geometry ---------------------------------------------------------------------------------
    def level_of(self, station, item: str) -> str | None:
        """The level the item's centre stands over, within one item height above its top; else None."""
        p = (np.linalg.inv(station.body_pose("shelf")) @ np.r_[station.body_pose(_body(item))[:3, 3], 1.0])[:3]
        if abs(p[0]) > SHELF_DEPTH_M / 2:
            return None
        for i, (level, top) in enumerate(zip(LEVELS, TIER_TOPS_M)):
            if abs(p[1] - _tier_y(i)) < TIER_WIDTH_M / 2 and top < p[2] < top + ITEM_HEIGHT_M:
                return level
        return None

    def success(self, station, variation) -> bool:
        item, level = variation.target
        body = station.plant.GetBodyByName(_body(item))
        v = station.plant.EvalBodySpatialVelocityInWorld(station.plant_context, body).translational()
        return self.level_of(station, item) == level and self.upright(station, item) and \
            np.linalg.norm(v) < 0.02 and station.arm.get_state().gripper_open

    def upright(self, station, item: str) -> bool:
        """Standing, not lying on its side: a tipped-over item on the right level is no success."""
        return station.body_pose(_body(item))[2, 2] > np.cos(np.radians(UPRIGHT_TOLERANCE_DEG))

    def loose_items(self, variation) -> tuple[str, ...]:
        return (_body(variation.target[0]),)

    # -- expert -----------------------------------------------------------------------------------
    def expert(self, station, variation) -> list[Waypoint]:
        """Top-down: above the item, grasp near its top, lift clear of the top level, over the named
        level, down and release, back up. Planned from the current state (holding or not)."""
        item, level = variation.target
        X_shelf = station.body_pose("shelf")
        shelf_top = X_shelf[2, 3] + TIER_TOPS_M[-1]
        X_item = station.body_pose(_body(item))
        keyframes: list[Waypoint] = []
        if self.holding(station, _body(item)):
            X_ee = station.arm.get_state().X_BaseEE
        else:
            X_now = station.arm.get_state().X_BaseEE
            if X_now[2, 3] < shelf_top + 0.05:  # replanning from low down (e.g. after a drop): rise first
                keyframes.append(Waypoint.from_pose(lift(X_now, shelf_top + 0.10 - X_now[2, 3]), gripper_open=True,
                                                    ignore_collision=True))
            top = X_item[2, 3] + ITEM_HEIGHT_M / 2
            yaw = _grasp_yaw(item, X_item)
            X_ee = top_down_grasp(np.r_[X_item[:2, 3], top - GRASP_BELOW_TOP_M], yaw)
            keyframes += [
                Waypoint.from_pose(lift(X_ee, APPROACH_M), gripper_open=True, ignore_collision=False),
                Waypoint.from_pose(X_ee, gripper_open=False, ignore_collision=True),
            ]
        tcp_above_item_bottom = X_ee[2, 3] - (X_item[2, 3] - ITEM_HEIGHT_M / 2)
        carry_z = shelf_top + CARRY_CLEAR_M + tcp_above_item_bottom
        if X_ee[2, 3] < carry_z - 0.01:
            keyframes.append(Waypoint.from_pose(lift(X_ee, carry_z - X_ee[2, 3]), gripper_open=False,
                                                ignore_collision=True))
        # Over the level's centre, the fingers closing along the shelf's depth: the hand's thin side
        # faces the neighbouring steps. The item's offset in the hand is kept.
        i = LEVELS.index(level)
        p_level = (X_shelf @ np.array([0.0, _tier_y(i), TIER_TOPS_M[i], 1.0]))[:3]
        place_yaw = closest_yaw(np.arctan2(X_shelf[1, 0], X_shelf[0, 0]) + np.pi / 2)
        offset = X_item[:2, 3] - X_ee[:2, 3]
        turn = place_yaw - np.arctan2(X_ee[1, 0], X_ee[0, 0])
        c, s = np.cos(turn), np.sin(turn)
        offset = np.array([[c, -s], [s, c]]) @ offset
        X_place = top_down_grasp(np.r_[p_level[:2] - offset, p_level[2] + PLACE_GAP_M + tcp_above_item_bottom],
                                 place_yaw)
        X_over = lift(X_place, max(carry_z - X_place[2, 3], APPROACH_M))
        keyframes += [
            Waypoint.from_pose(X_over, gripper_open=False, ignore_collision=False),
            Waypoint.from_pose(X_place, gripper_open=True, ignore_collision=True),
            Waypoint.from_pose(lift(X_place, APPROACH_M), gripper_open=True, ignore_collision=True),
        ]
        return keyframes

    def goal_change(self, variation, rng) -> GoalChange:
        """Once the item is grasped and lifted, the level changes (same item)."""
        item, level = variation.target
        others = [v for v in self.variations() if v.target[0] == item and v.target[1] != level]
        new = others[int(rng.integers(len(others)))]
        return GoalChange(original=variation, new=new, after_keyframe=3,
                          utterance=f"No, I changed my mind, {new.goal} instead.")

    def scene_objects(self, station) -> list[SceneObject]:
        objects = []
        for item, (shape, _, color, _) in ITEMS.items():
            objects.append(SceneObject(name=item, colour=color, shape=shape,
                                       position=tuple(station.body_pose(_body(item))[:3, 3].round(3))))
        X_shelf = station.body_pose("shelf")
        for i, (level, top) in enumerate(zip(LEVELS, TIER_TOPS_M)):
            p = (X_shelf @ np.array([0.0, _tier_y(i), top, 1.0]))[:3]
            objects.append(SceneObject(name=f"{level} shelf", colour=TIER_COLORS[i], shape="shelf level",
                                       position=tuple(p.round(3))))
        return objects

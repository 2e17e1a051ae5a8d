"""Stack blocks: put the named block on top of another named block (kept for unseen-task tests).

Four 5 cm cubes of different colours lie scattered on the table at random yaws. The expert grasps
the top block from above across two faces, and sets it down turned so that its faces line up
with the bottom block's (measured from the block's pose in the hand at replanning time, so a
block that slipped in the grasp is still aligned).
"""

from __future__ import annotations

import itertools

import numpy as np

from racer_real.contracts import Waypoint
from racer_real.tasks.base import GoalChange, SceneObject, Task, Variation
from racer_real.tasks.grasping import APPROACH_M, QUARTER_TURN, closest_yaw, grasp_keyframes, lift
from racer_real.tasks.scene import pose_xyz_yaw, rigid_object_sdf, top_down_grasp

BLOCKS = ("red", "green", "blue", "yellow")
SIZE_M = 0.05
BLOCK_KG = 0.10
MIN_SPACING_M = 0.12
REGION_X, REGION_Y = (0.38, 0.60), (-0.22, 0.22)
# Grasp above the centre: the pads make one point contact each, a pivot without torsional friction,
# and with the centre of mass below that pivot the block hangs upright instead of swinging round.
GRASP_Z_M = 0.037
PLACE_GAP_M = 0.008  # the top block is released this far above the bottom one
STACKED_XY_M = 0.02  # success: centres within this horizontally ...
STACKED_Z_TOL_M = 0.01  # ... and one block height apart within this


def _body(color: str) -> str:
    return f"{color}_block"


def _yaw(X: np.ndarray) -> float:
    return float(np.arctan2(X[1, 0], X[0, 0]))


def _quarter_turn_residual(angle: float) -> float:
    """A cube looks the same every quarter turn: the angle's offset from the nearest one, in [-pi/4, pi/4)."""
    return float((angle + np.pi / 4) % (np.pi / 2) - np.pi / 4)


class StackBlocks(Task):
    name = "stack_blocks"
    description = "stack the named block on top of the other named block"

    def variations(self) -> list[Variation]:
        return [Variation(task=self.name, index=i, goal=f"stack the {top} block on the {bottom} block",
                          target=(top, bottom)) for i, (top, bottom) in enumerate(itertools.permutations(BLOCKS, 2))]

    def add_to_plant(self, plant, parser) -> None:
        for color in BLOCKS:
            parser.AddModelsFromString(rigid_object_sdf(_body(color), "box", (SIZE_M,) * 3, color, BLOCK_KG,
                                                          contact_spheres=True), "sdf")

    def reset(self, station, variation, rng) -> None:
        centers: list[np.ndarray] = []
        while len(centers) < len(BLOCKS):  # rejection sampling: blocks at least MIN_SPACING_M apart
            p = np.array([rng.uniform(*REGION_X), rng.uniform(*REGION_Y)])
            if all(np.linalg.norm(p - c) >= MIN_SPACING_M for c in centers):
                centers.append(p)
        for color, (x, y) in zip(BLOCKS, centers):
            station.set_body_pose(_body(color), pose_xyz_yaw(x, y, SIZE_M / 2 + 0.001, rng.uniform(-np.pi, np.pi)))
        station.advance(0.3)

    def stacked(self, station, top: str, bottom: str) -> bool:
        p_top, p_bottom = station.body_pose(_body(top))[:3, 3], station.body_pose(_body(bottom))[:3, 3]
        return bool(np.linalg.norm(p_top[:2] - p_bottom[:2]) < STACKED_XY_M
                    and abs(p_top[2] - p_bottom[2] - SIZE_M) < STACKED_Z_TOL_M
                    and abs(p_bottom[2] - SIZE_M / 2) < STACKED_Z_TOL_M)  # the bottom block still on the table

    def success(self, station, variation) -> bool:
        top, bottom = variation.target
        body = station.plant.GetBodyByName(_body(top))
        v = station.plant.EvalBodySpatialVelocityInWorld(station.plant_context, body).translational()
        return self.stacked(station, top, bottom) and np.linalg.norm(v) < 0.02 and station.arm.get_state().gripper_open

    def holding(self, station, body: str) -> bool:
        """A block is gripped at its centre: within 3 cm of the hand in 3-D, not only under it (the
        block below the held one stands under the hand too)."""
        state = station.arm.get_state()
        p = station.body_pose(body)[:3, 3]
        return (not state.gripper_open and state.gripper_width_m > 0.01
                and np.linalg.norm(p - state.X_BaseEE[:3, 3]) < 0.03)

    def loose_items(self, variation) -> tuple[str, ...]:
        return (_body(variation.target[0]),)

    def expert(self, station, variation) -> list[Waypoint]:
        top, bottom = variation.target
        keyframes: list[Waypoint] = []
        X_top = station.body_pose(_body(top))
        if self.holding(station, _body(top)):
            X_ee = station.arm.get_state().X_BaseEE
        else:
            X_now = station.arm.get_state().X_BaseEE
            clear_z = 2 * SIZE_M + APPROACH_M
            if X_now[2, 3] < clear_z - 0.02:  # replanning from low down (e.g. after a drop): rise first
                keyframes.append(Waypoint.from_pose(lift(X_now, clear_z - X_now[2, 3]), gripper_open=True,
                                                    ignore_collision=True))
            # Fingers across two faces, where the TCP will be once it holds the block.
            yaw = closest_yaw(_yaw(X_top), QUARTER_TURN)  # a cube looks the same after a quarter turn
            X_ee = top_down_grasp(X_top[:3, 3] * [1, 1, 0] + [0, 0, GRASP_Z_M], yaw)
            keyframes += grasp_keyframes(X_ee[:3, 3], _yaw(X_ee))
        # Turn the hand so that the block, as it sits in the hand, lines up with the bottom block; the
        # block's offset from the TCP turns with the hand.
        X_bottom = station.body_pose(_body(bottom))
        turn = _quarter_turn_residual(_yaw(X_bottom) - _yaw(X_top))
        place_yaw = closest_yaw(_yaw(X_ee) + turn)
        delta = place_yaw - _yaw(X_ee)
        R = np.array([[np.cos(delta), -np.sin(delta)], [np.sin(delta), np.cos(delta)]])
        offset_xy = R @ (X_top[:2, 3] - X_ee[:2, 3])
        tcp_above_block_bottom = X_ee[2, 3] - (X_top[2, 3] - SIZE_M / 2)
        z = X_bottom[2, 3] + SIZE_M / 2 + PLACE_GAP_M + tcp_above_block_bottom
        X_place = top_down_grasp(np.r_[X_bottom[:2, 3] - offset_xy, z], place_yaw)
        keyframes += [
            Waypoint.from_pose(lift(X_place, APPROACH_M), gripper_open=False, ignore_collision=False),
            Waypoint.from_pose(X_place, gripper_open=True, ignore_collision=True),
            Waypoint.from_pose(lift(X_place, APPROACH_M), gripper_open=True, ignore_collision=True),
        ]
        return keyframes

    def goal_change(self, variation, rng) -> GoalChange:
        """Once the top block is lifted, the bottom block changes."""
        top, bottom = variation.target
        others = [v for v in self.variations() if v.target[0] == top and v.target[1] != bottom]
        new = others[int(rng.integers(len(others)))]
        return GoalChange(original=variation, new=new, after_keyframe=3,
                          utterance=f"No, I changed my mind, {new.goal} instead.")

    def scene_objects(self, station) -> list[SceneObject]:
        return [SceneObject(name=f"{c} block", colour=c, shape="cube",
                            position=tuple(station.body_pose(_body(c))[:3, 3].round(3))) for c in BLOCKS]

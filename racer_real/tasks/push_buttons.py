"""Push buttons: press the named coloured buttons in the given order (the paper's real task 3).

Each button is a small housing (a free body resting on the table, so the layout is randomised
per episode) with a cap on a prismatic joint: 10 mm of travel between joint limits, pushed up
against its upper limit by a preloaded Drake `PrismaticSpring` and damped by the joint's own
damping. A cap counts as pressed once it is displaced by more than `PRESSED_M`; presses are
recorded every simulation step through the station's monitor (with hysteresis, so one push is one
event), which is what lets the success predicate check the order.
"""

from __future__ import annotations

import itertools

import numpy as np
from pydrake.multibody.tree import PrismaticSpring

from racer_real.contracts import Waypoint
from racer_real.tasks.base import GoalChange, SceneObject, Task, Variation
from racer_real.tasks.grasping import lift
from racer_real.tasks.scene import contact_spheres_xml, link_xml, model_sdf, pose_xyz_yaw, top_down_grasp

BUTTONS = ("red", "green", "blue")
HOUSING_M = (0.08, 0.08, 0.03)  # x, y, height of each button's base
HOUSING_KG = 0.6
CAP_RADIUS_M, CAP_LENGTH_M, CAP_KG = 0.025, 0.02, 0.03
CAP_PROUD_M = 0.012  # how far the cap stands above the housing at rest
TRAVEL_M = 0.010
PRESSED_M = 0.006  # displacement that counts as a press
RELEASED_M = 0.003  # a press ends (and the next can start) once the cap is back above this
SPRING_N_M = 200.0
SPRING_PRELOAD_M = 0.010  # spring rest length above the upper limit: ~2 N holds the cap up
CAP_DAMPING_N_S_M = 2.0
# Closed finger pads reach this far below the TCP; pushing the TCP to the cap's rest top presses 9 of 10 mm.
PAD_BELOW_TCP_M = 0.009
PRESS_DEPTH_M = 0.009
ABOVE_M = 0.06  # pre-press height of the pads above the cap
MIN_SPACING_M = 0.12
REGION_X, REGION_Y = (0.38, 0.60), (-0.20, 0.20)


def _joint(color: str) -> str:
    return f"{color}_button_joint"


def button_sdf(color: str) -> str:
    hx, hy, hz = HOUSING_M
    spheres = contact_spheres_xml(f"{color}_button_base", "box", HOUSING_M, offset=(0, 0, hz / 2))
    base = link_xml(f"{color}_button_base", [("box", HOUSING_M, (0, 0, hz / 2, 0, 0, 0), "grey")], HOUSING_KG,
                    extra_collision_xml=spheres)
    cap_z = hz + CAP_PROUD_M - CAP_LENGTH_M / 2
    cap = link_xml(f"{color}_button", [("cylinder", (CAP_RADIUS_M, CAP_LENGTH_M), (0, 0, cap_z, 0, 0, 0), color)],
                   CAP_KG)
    joint = (f'<joint name="{_joint(color)}" type="prismatic"><parent>{color}_button_base</parent>'
             f'<child>{color}_button</child><axis><xyz expressed_in="__model__">0 0 1</xyz>'
             f"<limit><lower>{-TRAVEL_M}</lower><upper>0</upper></limit>"
             f"<dynamics><damping>{CAP_DAMPING_N_S_M}</damping></dynamics></axis></joint>")
    return model_sdf(f"{color}_button_unit", [base, cap], [joint])


def _goal(order: tuple[str, ...]) -> str:
    return "push the " + ", then the ".join(f"{c} button" for c in order)


class PushButtons(Task):
    name = "push_buttons"
    description = "push the named coloured buttons in the given order"

    def __init__(self):
        self._presses: list[str] = []
        self._down = dict.fromkeys(BUTTONS, False)

    def variations(self) -> list[Variation]:
        orders = [order for n in (1, 2, 3) for order in itertools.permutations(BUTTONS, n)]
        return [Variation(task=self.name, index=i, goal=_goal(order), target=order) for i, order in enumerate(orders)]

    def add_to_plant(self, plant, parser) -> None:
        for color in BUTTONS:
            parser.AddModelsFromString(button_sdf(color), "sdf")
            plant.AddForceElement(PrismaticSpring(plant.GetJointByName(_joint(color)), SPRING_PRELOAD_M, SPRING_N_M))

    # -- episode ---------------------------------------------------------------------------------
    def reset(self, station, variation, rng) -> None:
        self._presses.clear()
        self._down = dict.fromkeys(BUTTONS, False)
        centers: list[np.ndarray] = []
        while len(centers) < len(BUTTONS):  # rejection sampling: buttons at least MIN_SPACING_M apart
            p = np.array([rng.uniform(*REGION_X), rng.uniform(*REGION_Y)])
            if all(np.linalg.norm(p - c) >= MIN_SPACING_M for c in centers):
                centers.append(p)
        for color, (x, y) in zip(BUTTONS, centers):
            station.set_body_pose(f"{color}_button_base", pose_xyz_yaw(x, y, 0.0005, rng.uniform(-np.pi, np.pi)))
            station.set_joint_position(_joint(color), 0.0)
        station.advance(0.3)

    def monitors_steps(self) -> bool:
        return True

    def on_step(self, station) -> None:
        for color in BUTTONS:
            q = station.joint_position(_joint(color))
            if not self._down[color] and q < -PRESSED_M:
                self._down[color] = True
                self._presses.append(color)
            elif self._down[color] and q > -RELEASED_M:
                self._down[color] = False

    @property
    def presses(self) -> tuple[str, ...]:
        """Buttons pressed so far this episode, in order."""
        return tuple(self._presses)

    def _collapsed(self) -> tuple[str, ...]:
        """The press log with repeats merged: holding or re-pressing the same button is one press."""
        return tuple(c for i, c in enumerate(self._presses) if i == 0 or c != self._presses[i - 1])

    def _pressed_prefix(self, target: tuple[str, ...]) -> int:
        """How many of the target buttons have been pressed, in order, from the start."""
        done, n = self._collapsed(), 0
        while n < min(len(done), len(target)) and done[n] == target[n]:
            n += 1
        return n

    def success(self, station, variation) -> bool:
        return self._collapsed() == tuple(variation.target)  # extra or out-of-order presses fail

    # -- expert ----------------------------------------------------------------------------------
    def cap_top(self, station, color: str) -> np.ndarray:
        """The cap's top centre at rest (spring up), from the housing's pose."""
        X = station.body_pose(f"{color}_button_base")
        return X[:3, 3] + X[:3, 2] * (HOUSING_M[2] + CAP_PROUD_M)

    def expert(self, station, variation) -> list[Waypoint]:
        """Closed gripper: above each remaining button, press, back up; planned from the current state."""
        remaining = variation.target[self._pressed_prefix(variation.target):]
        keyframes: list[Waypoint] = []
        X_now = station.arm.get_state().X_BaseEE
        lowest = min(self.cap_top(station, c)[2] for c in BUTTONS) + PAD_BELOW_TCP_M + ABOVE_M
        if X_now[2, 3] < lowest - 0.01:  # replanning from low down (e.g. mid-press): rise straight up first
            keyframes.append(Waypoint.from_pose(lift(X_now, lowest - X_now[2, 3]), gripper_open=False,
                                                ignore_collision=True))
        for color in remaining:
            # The cap is round: keep the home yaw.
            X_press = top_down_grasp(self.cap_top(station, color) + [0, 0, PAD_BELOW_TCP_M - PRESS_DEPTH_M], 0.0)
            X_above = lift(X_press, PRESS_DEPTH_M + ABOVE_M)
            keyframes += [
                Waypoint.from_pose(X_above, gripper_open=False, ignore_collision=False),
                Waypoint.from_pose(X_press, gripper_open=False, ignore_collision=True),
                Waypoint.from_pose(X_above, gripper_open=False, ignore_collision=True),
            ]
        return keyframes

    def acted(self, station, keyframe: Waypoint) -> bool:
        """The button under `keyframe` has registered a press: a press 4 mm short of its depth looks
        like the expert's to a 2 cm reach check, yet nothing clicked."""
        under = min(BUTTONS, key=lambda c: np.linalg.norm(self.cap_top(station, c)[:2] - keyframe.position[:2]))
        return under in self._presses

    def goal_change(self, variation, rng) -> GoalChange:
        """One button: switch to another before pressing. Several: after the first press, keep the first
        button and change the rest (an order consistent with what was already done)."""
        target = variation.target
        if len(target) == 1:
            others = [v for v in self.variations() if len(v.target) == 1 and v.target != target]
            after = 1  # above the first button, nothing pressed yet
        else:
            others = [v for v in self.variations()
                      if len(v.target) == len(target) and v.target[0] == target[0] and v.target != target]
            after = 3  # the first button pressed and the arm back above it
        new = others[int(rng.integers(len(others)))]
        return GoalChange(original=variation, new=new, after_keyframe=after,
                          utterance=f"No, I changed my mind, {new.goal} instead.")

    def scene_objects(self, station) -> list[SceneObject]:
        return [SceneObject(name=f"{c} button", colour=c, shape="button",
                            position=tuple(self.cap_top(station, c).round(3))) for c in BUTTONS]

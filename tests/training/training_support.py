"""A tiny annotated episode store with real RGB-D observations (no simulator) and CI-size recipes.

Each episode: a top-down camera sees a red or blue cube on a grey table; the arm goes above the
cube, down to it and closes the gripper. Every other episode has a perturbation and its recovery.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from racer_real.contracts import CameraIntrinsics, Observation, Waypoint
from racer_real.dataset.schema import Episode, EpisodeInfo, Instructions, SceneObject, Step, TransitionType

from ci_sizes import CI_SUPERVISOR, ci_actor

DOWN = np.array([1.0, 0.0, 0.0, 0.0])  # EE +Z pointing down (x, y, z, w)
CUBE_M = 0.06
W, H = 96, 72
COLOURS = {"red": (230, 25, 25), "blue": (25, 50, 230)}
TRAINING_DIR = Path(__file__).resolve().parents[2] / "training"


def observation(cube_xy, colour: str, ee: Waypoint) -> Observation:
    """Top-down RGB-D (camera 1 m above the table) of one cube."""
    K = CameraIntrinsics.from_fov(W, H, 70.0)
    X_BaseCamera = np.eye(4)
    X_BaseCamera[:3, :3] = np.array([[0, -1, 0], [-1, 0, 0], [0, 0, -1]], dtype=float)
    X_BaseCamera[:3, 3] = [0.5, 0.0, 1.0]
    v, u = np.mgrid[0:H, 0:W]
    rx, ry = (u - K.cx) / K.fx, (v - K.cy) / K.fy
    depth = np.ones((H, W), np.float32)
    rgb = np.full((H, W, 3), 128, np.uint8)
    d_top = 1.0 - CUBE_M
    tx, ty = 0.5 - ry * d_top, -rx * d_top
    top = (np.abs(tx - cube_xy[0]) <= CUBE_M / 2) & (np.abs(ty - cube_xy[1]) <= CUBE_M / 2)
    depth[top] = d_top
    rgb[top] = COLOURS[colour]
    return Observation(rgb=rgb, depth_m=depth, intrinsics=K, X_BaseCamera=X_BaseCamera, joint_positions=np.zeros(7),
                       X_BaseEE=ee.pose(), gripper_width_m=0.08 if ee.gripper_open else 0.0,
                       gripper_open=ee.gripper_open, timestamp_s=0.0)


def wp(xyz, open_=True) -> Waypoint:
    return Waypoint(position=xyz, quat_xyzw=DOWN, gripper_open=open_, ignore_collision=False)


def episode(seed: int, task: str) -> Episode:
    rng = np.random.default_rng(seed)
    colour = ("red", "blue")[seed % 2]
    xy = rng.uniform([0.35, -0.25], [0.65, 0.25])
    home, above = wp([0.45, 0.0, 0.4]), wp([xy[0], xy[1], 0.2])
    down, grasp = wp([xy[0], xy[1], CUBE_M / 2]), wp([xy[0], xy[1], CUBE_M / 2], open_=False)
    rich = {"above": f"Move above the {colour} cube.", "down": f"Lower the gripper onto the {colour} cube.",
            "grasp": f"Close the gripper on the {colour} cube."}
    plan = [(home, above, "expert", "", "above"), (above, down, "expert", "", "down")]
    if seed % 2:  # a perturbation sends the arm 5 cm to the left; the recovery goes back down
        wrong = wp([xy[0], xy[1] + 0.05, CUBE_M / 2 + 0.03])
        plan = [plan[0], (above, wrong, "perturbation", "", "down"),
                (wrong, down, "recovery", "The gripper missed the cube to the left.", "down")]
    plan += [(down, grasp, "expert", "", "grasp"), (grasp, None, "expert", "", None)]
    steps = []
    for state, action, kind, reason, label in plan:
        text = rich[label] if label else ""
        if reason:
            text = f"{reason} {text}"
        steps.append(Step.from_observation(
            observation(xy, colour, state), action, transition_type=TransitionType(kind), failure_reason=reason,
            instructions=Instructions(heuristic=text, simple=rich[label] if label else "", rich=text,
                                      rich_no_failure_analysis=rich[label] if label else "")))
    info = EpisodeInfo(task=task, goal=f"grasp the {colour} cube", seed=seed,
                       scene_objects=(SceneObject(name=f"{colour} cube", colour=colour, shape="cube"),))
    return Episode(info=info, steps=tuple(steps))


CI_ACTOR = ci_actor(steps=6)


def write_recipe(folder: Path, name: str, **fields) -> Path:
    """A CI-size recipe next to copies of the shipped actor/supervisor YAMLs it names."""
    folder.mkdir(parents=True, exist_ok=True)
    for f in ("actor_tiny.yaml", "supervisor_tiny.yaml"):
        (folder / f).write_text((TRAINING_DIR / f).read_text())
    data = {"name": name, "actor_config": "actor_tiny.yaml", "supervisor_config": "supervisor_tiny.yaml",
            "actor_overrides": CI_ACTOR, "supervisor_overrides": CI_SUPERVISOR, "validation_fraction": 0.2,
            "validate_every": 3, "validation_samples": 4, "supervisor_validation_samples": 2,
            "supervisor_image_px": 32, "torch_threads": 1, **fields}
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path

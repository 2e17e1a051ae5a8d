"""What the policy server hosts: the `PolicyBackend` interface, a fixed-waypoint backend, and the
registry that builds a backend from a checkpoint folder's ``backend.yaml``."""

from __future__ import annotations

import abc
import dataclasses
import time
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

from racer_real.config import load_dataclass, to_plain
from racer_real.contracts import WAYPOINT_DIM, SceneBounds, Waypoint
from racer_real.errors import ConfigError, closest_names
from racer_real.serving.protocol import ACTION_CONVENTION, StepReply, StepRequest

BACKEND_FILE = "backend.yaml"


class PolicyBackend(abc.ABC):
    """A policy the server hosts (supervisor + actor, a scripted expert, a fixed answer).

    Contract: the server calls `handshake_info` once at start and sends it to every client, so it
    must be plain data with the keys in `protocol.HANDSHAKE_KEYS`; its camera size is what the
    server accepts. `step` is called from one worker thread, one request at a time, only for
    requests that passed validation and whose deadline has not expired; it must not modify the
    request's arrays (they are views of the received frames). An exception in `step` becomes a
    ``backend_error`` reply and the server keeps serving.
    """

    @abc.abstractmethod
    def handshake_info(self) -> dict:
        """model_ids, config, camera {width_px, height_px}, scene_bounds {lower, upper}, action_convention."""

    @abc.abstractmethod
    def step(self, request: StepRequest) -> StepReply:
        """The supervisor's assessment and instruction and the actor's next waypoint for one observation."""

    def close(self) -> None:
        """Release models and devices; the server calls it once when it stops."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class FixedWaypointConfig:
    """``backend.yaml`` of ``kind: fixed_waypoint``."""

    kind: str = "fixed_waypoint"
    # The 9-number answer: x y z (m), qx qy qz qw, gripper_open, ignore_collision.
    waypoint: tuple[float, ...] = (0.5, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    instruction: str = "hold the fixed waypoint"
    assessment: str = "fixed-waypoint backend: no supervisor, the observation is not looked at"
    camera_width_px: int = 848  # the D455's best depth mode
    camera_height_px: int = 480
    scene_bounds: SceneBounds = SceneBounds()
    # Stands in for model compute time when testing the transport (0 = answer at once).
    compute_delay_s: float = 0.0

    def __post_init__(self):
        if self.kind != "fixed_waypoint":
            raise ConfigError(f"FixedWaypointConfig needs kind 'fixed_waypoint', got {self.kind!r}")
        if len(self.waypoint) != WAYPOINT_DIM:
            raise ConfigError(f"waypoint needs {WAYPOINT_DIM} numbers (x y z qx qy qz qw gripper_open "
                              f"ignore_collision), got {len(self.waypoint)}")
        try:
            wp = Waypoint(position=self.waypoint[:3], quat_xyzw=self.waypoint[3:7],
                          gripper_open=self.waypoint[7] > 0.5, ignore_collision=self.waypoint[8] > 0.5)
        except ValueError as e:
            raise ConfigError(f"waypoint {list(self.waypoint)}: {e}") from None
        if not self.scene_bounds.contains(wp.position):
            raise ConfigError(f"waypoint position {list(self.waypoint[:3])} lies outside the scene bounds "
                              f"{self.scene_bounds.lower}..{self.scene_bounds.upper}")
        if self.camera_width_px <= 0 or self.camera_height_px <= 0 or self.compute_delay_s < 0:
            raise ConfigError("camera size must be positive and compute_delay_s >= 0")


class FixedWaypointBackend(PolicyBackend):
    """Answers every step with the same waypoint: the backend of transport benches and link tests,
    and a safe stand-in while commissioning a station (the arm goes to one known pose)."""

    def __init__(self, config: FixedWaypointConfig = FixedWaypointConfig()):
        self.config = config
        self._waypoint = Waypoint.from_array(np.asarray(config.waypoint, dtype=float))
        self.steps_served = 0

    def handshake_info(self) -> dict:
        c = self.config
        return {
            "model_ids": {"backend": "fixed_waypoint", "supervisor": "none", "actor": "none"},
            "config": to_plain(c),
            "camera": {"width_px": c.camera_width_px, "height_px": c.camera_height_px},
            "scene_bounds": {"lower": list(c.scene_bounds.lower), "upper": list(c.scene_bounds.upper)},
            "action_convention": dict(ACTION_CONVENTION),
        }

    def step(self, request: StepRequest) -> StepReply:
        t0 = time.perf_counter()
        if self.config.compute_delay_s:
            time.sleep(self.config.compute_delay_s)
        instruction = request.operator_instruction or self.config.instruction
        self.steps_served += 1
        return StepReply(assessment=self.config.assessment, instruction=instruction, ask_for_help=False,
                         waypoint=self._waypoint, timings_ms={"backend_ms": (time.perf_counter() - t0) * 1e3})


def _load_fixed_waypoint(checkpoint_dir: Path, data: dict) -> PolicyBackend:
    return FixedWaypointBackend(load_dataclass(FixedWaypointConfig, data, where=f"{checkpoint_dir / BACKEND_FILE}"))


def backend_kinds() -> dict[str, Callable[[Path, dict], PolicyBackend]]:
    """The registry: ``kind`` in backend.yaml -> loader(checkpoint_dir, yaml mapping). Add kinds here."""
    from racer_real.serving.expert_backend import BACKEND_KIND, load_scripted_expert  # imports Drake when used
    from racer_real.serving.racer_backend import load_racer_backend  # imports torch when used

    return {"fixed_waypoint": _load_fixed_waypoint, BACKEND_KIND: load_scripted_expert, "racer": load_racer_backend}


def load_backend(checkpoint_dir: str | Path) -> PolicyBackend:
    """Build the backend that ``checkpoint_dir/backend.yaml`` names (``kind: ...`` plus its settings)."""
    checkpoint_dir = Path(checkpoint_dir)
    path = checkpoint_dir / BACKEND_FILE
    if not path.is_file():
        raise ConfigError(f"{path} does not exist: a checkpoint folder for `serve` needs a {BACKEND_FILE} "
                          f"with `kind: <one of {sorted(backend_kinds())}>`")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML: {e}") from None
    if not isinstance(data, dict) or not isinstance(data.get("kind"), str):
        raise ConfigError(f"{path}: needs a `kind:` key, one of {sorted(backend_kinds())}")
    kinds = backend_kinds()
    if data["kind"] not in kinds:
        raise ConfigError(f"{path}: unknown backend kind {data['kind']!r}; {closest_names(data['kind'], list(kinds))}")
    return kinds[data["kind"]](checkpoint_dir, data)

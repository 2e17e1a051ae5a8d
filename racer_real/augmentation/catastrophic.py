"""Catastrophic failures: scene changes no robot action can undo (a person must reset the scene).

RACER defines them (objects knocked over or off the table) but never generates them; the
supervisor needs them to learn to ask for help. Detected from the plant's ground truth against
the poses every free body had right after the episode's reset:

- off the table: a body's centre below the table top, or beyond the table's edge;
- out of reach: still on the table but pushed outside the scene bounds the arm works in;
- knocked over: a body whose orientation matters tilted further than `tilt_deg`;
- out of place: a fixture (cabinet, shelf) shoved or turned, which jams its drawers or
  misaligns its boards for every later expert action.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from racer_real.contracts import rotation_between_deg
from racer_real.errors import ConfigError

if TYPE_CHECKING:
    from racer_real.station.station import DrakeStation


@dataclasses.dataclass(frozen=True, kw_only=True)
class CatastrophicConfig:
    """Thresholds of the detector; body names are the plant's."""

    table_margin_m: float = 0.03  # a body whose centre is this far below the table top has fallen off
    tilt_deg: float = 45.0  # an upright body tilted further than this from its start is knocked over
    fixture_shift_m: float = 0.04  # a fixture moved further than this is out of place
    fixture_turn_deg: float = 10.0  # ... or turned further than this
    check_reach: bool = True  # a body pushed outside the scene bounds is out of the arm's reach
    # Bodies whose orientation says nothing (round fruit, cubes that look the same on any face).
    orientation_free: tuple[str, ...] = ("apple", "lemon", "banana", "red_block", "green_block", "blue_block",
                                         "yellow_block")
    fixtures: tuple[str, ...] = ("cabinet", "shelf")  # heavy furniture the expert's plan is anchored to

    def __post_init__(self):
        for name in ("table_margin_m", "tilt_deg", "fixture_shift_m", "fixture_turn_deg"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"catastrophic.{name} must be positive, got {getattr(self, name)}")
        if self.tilt_deg >= 180:
            raise ConfigError(f"catastrophic.tilt_deg must be below 180, got {self.tilt_deg}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Catastrophe:
    body: str  # the plant body that gave it away
    kind: str  # off_table | out_of_reach | knocked_over | out_of_place
    reason: str  # one sentence for the failure_reason field

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


def readable(body: str) -> str:
    """'juice_box' -> 'juice box', 'red_button_base' -> 'red button'."""
    return body.removesuffix("_base").replace("_", " ")


def _tilt_deg(R_start: np.ndarray, R_now: np.ndarray) -> float:
    """How far the body's start-up axis has tipped (yaw about the vertical does not count)."""
    up_start = R_start.T @ np.array([0.0, 0.0, 1.0])  # world up in body coordinates at the start
    up_now = R_now @ up_start
    return math.degrees(math.acos(float(np.clip(up_now[2], -1.0, 1.0))))


class SceneMonitor:
    """Remembers the free bodies' poses at construction (call it right after `station.reset`);
    `check()` returns the first catastrophe in the current state, or None."""

    def __init__(self, station: "DrakeStation", config: CatastrophicConfig = CatastrophicConfig()):
        self._station = station
        self._config = config
        plant = station.plant
        self._bodies = sorted(plant.get_body(i).name() for i in plant.GetFloatingBaseBodies())
        self._start = {name: station.body_pose(name) for name in self._bodies}

    @property
    def bodies(self) -> tuple[str, ...]:
        return tuple(self._bodies)

    def check(self) -> Catastrophe | None:
        cfg, s = self._config, self._station
        size, centre = s.scenario.table_size_m, s.scenario.table_center_xy_m
        for name in self._bodies:
            X0, X = self._start[name], s.body_pose(name)
            p = X[:3, 3]
            thing = readable(name)
            beyond_edge = abs(p[0] - centre[0]) > size[0] / 2 or abs(p[1] - centre[1]) > size[1] / 2
            if p[2] < -cfg.table_margin_m or beyond_edge:
                return Catastrophe(body=name, kind="off_table", reason=f"The {thing} fell off the table.")
            if name in cfg.fixtures:
                shift = float(np.linalg.norm(p[:2] - X0[:2, 3]))
                turn = rotation_between_deg(X0[:3, :3], X[:3, :3])
                moved = ([f"shoved {100 * shift:.0f} cm"] if shift > cfg.fixture_shift_m else []) + (
                    [f"turned {turn:.0f} degrees"] if turn > cfg.fixture_turn_deg else [])
                if moved:  # (a turned fixture is named as turned: "shoved 0 cm" would be no reason)
                    jam = " and its drawers may jam" if name == "cabinet" else ""
                    return Catastrophe(body=name, kind="out_of_place",
                                       reason=f"The {thing} was {' and '.join(moved)} out of place{jam}.")
            elif name not in cfg.orientation_free and _tilt_deg(X0[:3, :3], X[:3, :3]) > cfg.tilt_deg:
                return Catastrophe(body=name, kind="knocked_over", reason=f"The {thing} was knocked over.")
            if cfg.check_reach and s.scenario.bounds.contains(X0[:3, 3]) and not s.scenario.bounds.contains(p):
                return Catastrophe(body=name, kind="out_of_reach",
                                   reason=f"The {thing} was pushed out of the robot's reach.")
        return None

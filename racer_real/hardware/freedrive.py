"""Free-drive (kinesthetic teaching) on a Panda: a zero-stiffness joint impedance tracker.

franky's guide for hand-guiding without Desk's guiding buttons: a `JointImpedanceTracker` with
stiffness 0 leaves gravity compensation plus a little damping, so a person can move the arm
while the state streams. `set_guiding_mode` is not used (franky-sim crashes on it, and it needs
the pilot buttons). Leaving the session runs franky's `TorqueStopMotion`, which ramps the torque
into pure damping and brings the arm to rest; the arm then holds still.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator

import numpy as np

from racer_real.contracts import ArmState
from racer_real.errors import ConfigError, DeviceError

logger = logging.getLogger(__name__)


class FreeDrive:
    """A running free-drive session; a context manager that streams `ArmState`s."""

    def __init__(self, franky, robot, read_state: Callable[[], ArmState], *, period_s: float,
                 damping: np.ndarray):
        if period_s <= 0:
            raise ConfigError(f"free-drive period_s must be positive, got {period_s}")
        self._franky, self._robot, self._read_state = franky, robot, read_state
        self._period_s = period_s
        self._damping = np.asarray(damping, dtype=float)
        self._tracker = None

    def __enter__(self) -> "FreeDrive":
        try:
            self._tracker = self._franky.JointImpedanceTracker(
                self._robot, stiffness=np.zeros(7), damping=self._damping, period=self._period_s)
        except self._franky.ControlException as e:
            raise DeviceError(f"free-drive could not start: {e}") from None
        logger.info("free-drive on: the arm can be moved by hand")
        return self

    def __exit__(self, *exc) -> bool:
        self.stop()
        return False

    @property
    def running(self) -> bool:
        return self._tracker is not None and self._tracker.is_running

    def states(self, duration_s: float | None = None) -> Iterator[ArmState]:
        """Yield the measured state once per period until `duration_s` passes, the controller stops
        (a reflex) or the caller breaks out."""
        if self._tracker is None:
            raise DeviceError("free-drive is not running: use `with arm.free_drive() as fd:`")
        t_end = None if duration_s is None else time.perf_counter() + duration_s
        while self._tracker.tick() is not None:
            yield self._read_state()
            if t_end is not None and time.perf_counter() >= t_end:
                return
        raise DeviceError("free-drive stopped on its own (a reflex or a lost connection): check the robot's "
                          "error in Desk, then reconnect")

    def stop(self) -> None:
        """Bring the arm to rest and leave torque control; safe to call twice."""
        tracker, self._tracker = self._tracker, None
        if tracker is None:
            return
        try:
            tracker.stop()
        except self._franky.ControlException as e:
            logger.warning("free-drive stop: %s", e)
            if self._robot.has_errors:
                self._robot.recover_from_errors()
        logger.info("free-drive off: the arm holds its pose")

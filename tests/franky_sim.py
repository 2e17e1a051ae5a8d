"""Connecting to the franky-sim that tools/test.sh starts.

franky-sim opens its TCP port before its libfranka server answers reliably: on a loaded machine
the first handshake can end in "libfranka: Connection timeout" (seen in CI). A few spaced tries
keep one slow start-up from failing every simulator test; a simulator that stays silent still fails.
"""

import contextlib
import time

from racer_real.errors import DeviceError
from racer_real.hardware.franky_arm import FrankyArm, FrankyArmConfig

CONNECT_TRIES = 4
PAUSE_S = 5.0


@contextlib.contextmanager
def connected_arm(config: FrankyArmConfig):
    arm = FrankyArm(config)
    for attempt in range(1, CONNECT_TRIES + 1):
        try:
            arm.connect()
            break
        except DeviceError as e:
            if "Connection timeout" not in str(e) or attempt == CONNECT_TRIES:
                raise
            time.sleep(PAUSE_S)
    try:
        yield arm
    finally:
        arm.disconnect()

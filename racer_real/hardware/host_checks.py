"""Small checks of this machine and its network, shared by the arm adapter and the doctor."""

from __future__ import annotations

import errno
import platform
import socket
from pathlib import Path

FCI_PORT = 1337  # libfranka's command port on the robot (franky-sim listens on it too)
GRIPPER_PORT = 1338


def tcp_probe(host: str, port: int, timeout_s: float) -> str:
    """'open', 'refused' or 'unreachable' for a TCP port, within timeout_s.

    libfranka waits a minute on an address that does not answer; this answers in timeout_s. The
    probe connects and closes at once, which the robot (and franky-sim) treat as a client that left.
    """
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return "open"
    except ConnectionRefusedError:
        return "refused"
    except socket.timeout:
        return "unreachable"
    except OSError as e:
        if e.errno in (errno.ECONNREFUSED,):
            return "refused"
        return "unreachable"


def has_realtime_kernel() -> bool:
    """True on a PREEMPT_RT kernel, which libfranka needs for its 1 kHz loop on a real arm."""
    flag = Path("/sys/kernel/realtime")
    if flag.exists():
        return flag.read_text().strip() == "1"
    return "PREEMPT_RT" in platform.uname().version

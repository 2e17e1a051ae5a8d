"""One exception root for the whole toolkit; every message says what was wrong and what to do."""


class RacerError(Exception):
    """Root of every error racer_real raises on purpose."""


class ConfigError(RacerError, ValueError):
    """A config file, preset name or command-line value is invalid."""


class UnreachableError(RacerError):
    """A waypoint has no inverse-kinematics solution inside the joint limits."""


class SafetyLimitError(RacerError):
    """A command was refused before any motion because it breaks a safety limit."""


class NotConnectedError(RacerError):
    """A device was used before `connect()` or after `disconnect()`."""


class DeviceError(RacerError):
    """A camera or arm reported a failure (unreachable, timeout, hardware fault)."""


class SimulationDivergedError(DeviceError):
    """The twin's physics produced non-finite values (a violent contact); the motion was undone."""


class CalibrationError(RacerError):
    """Calibration data is missing, stale, mismatched or could not be solved."""


class DatasetError(RacerError):
    """An episode store or episode is invalid, missing or from an unsupported schema."""


class ProtocolError(RacerError):
    """A policy-server message is malformed, unauthenticated or from another version."""


def closest_names(name: str, valid: list[str] | tuple[str, ...], n: int = 3) -> str:
    """A short "did you mean" hint for unknown preset or key names."""
    import difflib

    close = difflib.get_close_matches(name, list(valid), n=n, cutoff=0.4)
    if close:
        return "did you mean " + " or ".join(repr(c) for c in close) + "?"
    return "valid names: " + ", ".join(sorted(valid))

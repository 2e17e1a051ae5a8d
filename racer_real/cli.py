"""The command-line contract shared by every racer_real command (DESIGN.md):
`--help`, `--seed S`, `--json PATH`, `--camera-pose X Y Z ROLL PITCH YAW`, exit 0 only on success."""

from __future__ import annotations

import argparse
import json
import logging
import platform
import signal
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Callable

from racer_real.config import atomic_write_text
from racer_real.errors import RacerError

logger = logging.getLogger(__name__)

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def add_common_args(parser: argparse.ArgumentParser, station: bool = True) -> None:
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--json", type=Path, metavar="PATH", help="write the machine-readable result here")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    if station:
        from racer_real.station.domain import DOMAIN_NAMES  # here: the station package imports Drake

        parser.add_argument("--scenario", type=Path, metavar="YAML",
                            help="station scenario YAML (default: station/default.yaml)")
        parser.add_argument("--camera-pose", type=float, nargs=6, metavar=("X", "Y", "Z", "ROLL", "PITCH", "YAW"),
                            help="camera pose in the robot base frame (metres, degrees); overrides the scenario")
        parser.add_argument("--meshcat", action="store_true", help="serve Drake's Meshcat viewer and print its URL")
        parser.add_argument("--domain", choices=DOMAIN_NAMES, default=None,
                            help="the clean twin (sim), its shifted 'real' domain for sim-to-real experiments, or "
                                 "one half of it (real_appearance, real_geometry) (default: the scenario's)")


def add_device_args(parser: argparse.ArgumentParser) -> None:
    """--sim (the Drake twin) or real hardware (--robot-ip, --camera-serial / --camera-file)."""
    from racer_real.hardware.cli import add_hardware_arguments

    parser.add_argument("--sim", action="store_true", help="use the Drake twin for arm and camera")
    add_hardware_arguments(parser)


def scenario_from_args(args):
    from racer_real.station import load_scenario

    overrides = {"meshcat": True} if getattr(args, "meshcat", False) else None
    return load_scenario(args.scenario, camera_pose=args.camera_pose, overrides=overrides,
                         domain=getattr(args, "domain", None))


def run_command(name: str, body: Callable[[argparse.Namespace], dict], parser: argparse.ArgumentParser,
                argv=None) -> int:
    """Parse, run `body(args) -> result dict`, write `--json`, map errors to one clear line.

    `body` sets result["ok"] = False for a run that completed but failed its goal (exit 1).
    """
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    for noisy in ("drake",):
        logging.getLogger(noisy).setLevel(logging.ERROR)
    started = time.time()
    result: dict = {"command": name, "argv": list(sys.argv[1:] if argv is None else argv)}
    code = EXIT_OK
    previous_sigterm = _unwind_on_sigterm()
    try:
        result.update(body(args))
        if result.get("ok") is False:
            code = EXIT_FAILED
    except RacerError as e:
        print(f"error: {e}", file=sys.stderr)
        result.update(ok=False, error=str(e), error_type=type(e).__name__)
        code = EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        result.update(ok=False, error="interrupted")
        code = 130
    except Exception as e:  # an unexpected failure still produces its JSON and a non-zero exit
        traceback.print_exc()
        result.update(ok=False, error=f"{type(e).__name__}: {e}", error_type=type(e).__name__)
        code = EXIT_FAILED
    finally:
        if previous_sigterm is not None:
            signal.signal(signal.SIGTERM, previous_sigterm)
    result.setdefault("ok", code == EXIT_OK)
    result["wall_time_s"] = round(time.time() - started, 3)
    result["machine"] = {"platform": platform.platform(), "python": platform.python_version()}
    if getattr(args, "json", None):
        atomic_write_text(args.json, json.dumps(result, indent=2, default=str))
    return code


def _interrupted(signum, frame):
    raise KeyboardInterrupt


def _unwind_on_sigterm():
    """SIGTERM (`kill`, a scheduler's time limit) unwinds like Ctrl-C, so every `finally` runs:
    worker processes are stopped, partial files removed, the --json written. Returns the previous
    handler (None off the main thread, where Python cannot set one)."""
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, _interrupted)


def progress_bar(iterable=None, **kwargs):
    """A tqdm bar on stderr. Into a log file (stderr not a terminal) it is redrawn at most every 30 s,
    so an hour-long run leaves a readable log instead of megabytes of bars."""
    from tqdm import tqdm

    kwargs.setdefault("file", sys.stderr)
    if not getattr(kwargs["file"], "isatty", lambda: False)():
        kwargs.setdefault("mininterval", 30.0)
    return tqdm(iterable, **kwargs)

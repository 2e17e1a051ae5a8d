"""`python -m racer_real.run`: the robot-side loop. Observe, ask the policy server, check, execute.

    python -m racer_real.run --server tcp://127.0.0.1:5555 --insecure --sim --task pick_and_place_fruit
    python -m racer_real.run --server tcp://gpu-box:5555 --client-key robot1.key_secret --server-key server.key \\
        --robot-ip 172.16.0.2 --camera-serial 123456789 --calibration calibration/123456789.yaml \\
        --goal "put the apple in the blue bowl"

`--sim` runs episodes in the Drake twin (seed `--seed + k`, success from the task predicate);
real hardware uses `--robot-ip` and `--camera-serial` / `--camera-file`. Operator console on stdin
(when it is a terminal, or with --console): type an instruction to override the supervisor for one
step, `goal <text>` to change the goal, `pause`, `resume`, `done`, `abort`. `--operator-script FILE`
plays `STEP COMMAND` lines instead. Every episode is logged under --log-dir (crash-safe) and can
be replayed with `python -m racer_real.runtime replay EPISODE_DIR --out video.mp4`.
Exit 0 only when every episode succeeded.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

from racer_real.cli import add_common_args, run_command, scenario_from_args
from racer_real.errors import ConfigError
from racer_real.runtime.console import Console, ScriptedConsole, StdinConsole
from racer_real.runtime.episode_log import EpisodeLog, replay
from racer_real.runtime.loop import LoopConfig, RobotLoop
from racer_real.runtime.safety import SafetyConfig, WaypointValidator

DEFAULT_LOG_DIR = Path("out/run")


def build_parser() -> argparse.ArgumentParser:
    from racer_real.hardware.cli import add_hardware_arguments

    parser = argparse.ArgumentParser(prog="python -m racer_real.run", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--server", required=True, help="policy server endpoint, e.g. tcp://gpu-box:5555")
    security = parser.add_mutually_exclusive_group()
    security.add_argument("--client-key", type=Path, help="this robot's NAME.key_secret (CURVE)")
    security.add_argument("--insecure", action="store_true", help="plaintext; only for a loopback server")
    parser.add_argument("--server-key", type=Path, help="the server's public server.key (with --client-key)")
    parser.add_argument("--timeout-s", type=float, default=5.0, help="hold the arm after this long without a reply")
    parser.add_argument("--sim", action="store_true", help="the Drake twin stands in for arm and camera")
    parser.add_argument("--task", help="task of the twin (with --sim), e.g. pick_and_place_fruit")
    parser.add_argument("--variation", type=int, help="goal variation of the twin (default: drawn from the seed)")
    parser.add_argument("--episodes", type=int, default=1, help="episodes to run (default 1)")
    parser.add_argument("--goal", help="task goal text (required on hardware; overrides the twin's)")
    parser.add_argument("--calibration", type=Path, help="eye-to-hand calibration YAML of the camera (hardware)")
    parser.add_argument("--max-steps", type=int, default=25, help="motions per episode (default 25)")
    parser.add_argument("--max-translation-m", type=float, default=SafetyConfig.max_translation_m,
                        help="per-step translation limit of a waypoint")
    parser.add_argument("--max-rotation-deg", type=float, default=SafetyConfig.max_rotation_deg,
                        help="per-step rotation limit of a waypoint")
    parser.add_argument("--log-dir", type=Path, default=DEFAULT_LOG_DIR, help=f"episode logs (default {DEFAULT_LOG_DIR})")
    parser.add_argument("--video", choices=["none", "gif", "mp4"], default="none",
                        help="replay each episode into a captioned video in its log folder")
    console = parser.add_mutually_exclusive_group()
    console.add_argument("--console", action="store_true", help="read operator commands from stdin")
    console.add_argument("--operator-script", type=Path, help="`STEP COMMAND` lines played as the operator")
    add_common_args(parser)
    add_hardware_arguments(parser)
    return parser


def _client(args):
    from racer_real.serving import ClientKeys, PolicyClient
    from racer_real.serving.server import is_loopback_endpoint

    if args.client_key:
        if not args.server_key:
            raise ConfigError("--client-key needs --server-key (the server's public server.key)")
        return PolicyClient(args.server, ClientKeys.load(args.client_key, args.server_key), timeout_s=args.timeout_s)
    if not args.insecure:
        raise ConfigError("pass --client-key KEY --server-key server.key, or --insecure for a loopback server")
    if not is_loopback_endpoint(args.server):
        raise ConfigError(f"--insecure is allowed only for a loopback server, not {args.server}")
    return PolicyClient(args.server, None, timeout_s=args.timeout_s)


def _console(args) -> Console:
    if args.operator_script:
        return ScriptedConsole.from_file(args.operator_script, echo=sys.stdout)
    if args.console or sys.stdin.isatty():
        return StdinConsole()
    return ScriptedConsole([], echo=sys.stdout)


def _environments(args):
    """Yields (environment, bounds) per episode."""
    from racer_real.runtime.environment import HardwareEnvironment, SimEnvironment

    if args.sim:
        if not args.task:
            raise ConfigError("--sim needs --task TASK (e.g. pick_and_place_fruit)")
        from racer_real.station import DrakeStation

        scenario = scenario_from_args(args)
        station = DrakeStation(scenario, task=args.task, seed=args.seed, variation=args.variation)
        for k in range(args.episodes):
            if k:
                station.reset(seed=args.seed + k, variation=args.variation)
            yield SimEnvironment(station), scenario.bounds
        return
    from racer_real.calibration.store import load_calibration
    from racer_real.contracts import SceneBounds
    from racer_real.hardware.cli import open_arm, open_camera

    if not (args.robot_ip and (args.camera_serial or args.camera_file)):
        raise ConfigError("pass --sim, or real hardware: --robot-ip and --camera-serial / --camera-file")
    if not (args.goal and args.calibration):
        raise ConfigError("on hardware pass --goal TEXT and --calibration FILE (from `python -m racer_real.calibrate`)")
    arm, camera = open_arm(args), open_camera(args)
    with arm, camera:
        record = load_calibration(args.calibration, expected_serial=camera.serial)
        for _ in range(args.episodes):
            yield HardwareEnvironment(arm, camera, record.X_BaseCamera, str(args.calibration), args.goal), SceneBounds()


def _percentile(values: list[float], q: float) -> float:
    values = sorted(values)
    return values[min(len(values) - 1, int(round(q * (len(values) - 1))))]


def _run(args) -> dict:
    if args.episodes < 1 or args.max_steps < 1:
        raise ConfigError("--episodes and --max-steps must be at least 1")
    console = _console(args)
    config = LoopConfig(max_steps=args.max_steps)
    episodes, timings = [], []
    with _client(args) as client:
        info = client.handshake()
        print(f"server {info.server_id}: models {info.model_ids}", flush=True)
        for env, bounds in _environments(args):
            validator = WaypointValidator(SafetyConfig(workspace=bounds, max_translation_m=args.max_translation_m,
                                                       max_rotation_deg=args.max_rotation_deg))
            episode_meta = env.sim_episode()
            with EpisodeLog(args.log_dir, args.task or "real", episode_meta.episode_id if episode_meta
                            else f"{args.seed}-{len(episodes)}") as log:
                result = RobotLoop(env, client, validator, console, log, config).run(args.goal)
            summary = result.summary()
            summary.pop("step_timings_ms")
            if env.sim_episode() is not None:
                summary.update(seed=env.station.seed, variation=env.sim_episode().variation,
                               motions_executed=env.station.arm.motions_executed)
            if args.video != "none":
                summary["video"] = str(replay(result.log_folder, Path(result.log_folder) / f"replay.{args.video}"))
            episodes.append(summary)
            timings += result.step_timings_ms
            print(f"episode {len(episodes)}: {result.outcome.value}, success {result.success}, "
                  f"{result.motions} motions, {result.holds} holds; log {result.log_folder}", flush=True)
    console.close()
    latency = {}
    for key in sorted({k for t in timings for k in t}):
        values = [t[key] for t in timings if key in t]
        latency[key] = {"median": round(statistics.median(values), 2), "p90": round(_percentile(values, 0.9), 2)}
    if latency:
        print(f"{'step latency (ms)':<28} {'median':>9} {'p90':>9}")
        for key, v in latency.items():
            print(f"{key:<28} {v['median']:>9.1f} {v['p90']:>9.1f}")
    successes = sum(bool(e["success"]) for e in episodes)
    return {"server": args.server, "model_ids": info.model_ids, "task": args.task, "episodes": len(episodes),
            "successes": successes, "episode_results": episodes, "step_latency_ms": latency,
            "ok": successes == len(episodes)}


def main(argv=None) -> int:
    return run_command("run", _run, build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())

"""Full step latency of the robot loop (observe + transport + backend + validate + execute + log)
with the scripted-expert backend, served over loopback by a `serve` process (plaintext and CURVE),
side by side with the same loop calling the backend in-process (no transport) in the same run.

    python bench/runtime.py --episodes 2
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
import uuid
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "runtime"))

PHASES = ["observe_ms", "round_trip_ms", "transport_ms", "server.expert_ms", "validate_ms", "execute_ms", "log_ms",
          "step_ms"]


class InProcessClient:
    """The baseline: the backend called directly, as if the model ran on the robot machine."""

    def __init__(self, backend):
        self.backend, self.server_info = backend, None

    def step(self, observation, goal, prev_instruction, operator_instruction=None, episode=None):
        from racer_real.serving.protocol import StepRequest

        t0 = time.perf_counter()
        reply = self.backend.step(StepRequest(request_id=uuid.uuid4().hex, session="local", deadline_s=time.time() + 60,
                                              goal=goal, prev_instruction=prev_instruction,
                                              operator_instruction=operator_instruction, observation=observation,
                                              episode=episode))
        reply.timings_ms["round_trip_ms"] = (time.perf_counter() - t0) * 1e3
        return reply  # raw_waypoint None: the loop validates the waypoint itself


def run_episodes(client, episodes: int, log_root: Path) -> tuple[list[dict], int]:
    from racer_real.runtime import EpisodeLog, LoopConfig, RobotLoop, SafetyConfig, ScriptedConsole, WaypointValidator
    from racer_real.runtime.environment import SimEnvironment
    from racer_real.station import DrakeStation, load_scenario

    scenario = load_scenario()
    station = DrakeStation(scenario, task="pick_and_place_fruit", seed=0)
    timings, successes = [], 0
    for k in range(episodes):
        station.reset(seed=k, variation=5)  # banana -> green tray: the expert's reliable variation
        env = SimEnvironment(station)
        with EpisodeLog(log_root, "bench", env.episode_id) as log:
            result = RobotLoop(env, client, WaypointValidator(SafetyConfig(workspace=scenario.bounds)),
                               ScriptedConsole(), log, LoopConfig(max_steps=8)).run()
        successes += bool(result.success)
        timings += result.step_timings_ms[1:] if k == 0 else result.step_timings_ms  # first step builds the twin
    return timings, successes


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=2)
    args = parser.parse_args()
    from racer_real.serving import ClientKeys, PolicyClient
    from racer_real.serving.expert_backend import ScriptedExpertBackend
    from racer_real.serving.keys import create_client_keys, create_server_keys
    from runtime_helpers import expert_checkpoint, free_port, spawn_serve, stop_process

    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        results["in-process (no transport)"] = run_episodes(InProcessClient(ScriptedExpertBackend()), args.episodes,
                                                            tmp / "logs")
        ckpt = expert_checkpoint(tmp / "ckpt")
        create_server_keys(tmp / "keys")
        create_client_keys(tmp / "keys", "bench")
        keys = ClientKeys.load(tmp / "keys" / "client_secrets" / "bench.key_secret", tmp / "keys" / "server.key")
        for name, extra, client_keys in [("served, plaintext loopback", ["--insecure"], None),
                                         ("served, CURVE loopback", ["--keys", str(tmp / "keys")], keys)]:
            endpoint = f"tcp://127.0.0.1:{free_port()}"
            server = spawn_serve(ckpt, endpoint, *extra)
            try:
                with PolicyClient(endpoint, client_keys, timeout_s=60.0) as client:
                    results[name] = run_episodes(client, args.episodes, tmp / "logs")
            finally:
                stop_process(server)
    print(f"machine: {platform.platform()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
          f"load average {os.getloadavg()[0]:.1f}")
    print(f"pick_and_place_fruit, {args.episodes} episodes per row, scripted expert, 848x480 RGB-D; ms, median (p90)")
    names = list(results)
    print(f"{'phase':<18}" + "".join(f"{n:>30}" for n in names))
    for phase in PHASES:
        cells = []
        for n in names:
            values = sorted(t[phase] for t in results[n][0] if phase in t)
            cells.append(f"{statistics.median(values):>14.1f} ({values[int(0.9 * (len(values) - 1))]:>8.1f})"
                         if values else f"{'-':>25}")
        print(f"{phase:<18}" + "".join(f"{c:>30}" for c in cells))
    print(f"{'steps / successes':<18}" + "".join(f"{f'{len(results[n][0])} / {results[n][1]}':>30}" for n in names))
    return 0


if __name__ == "__main__":
    sys.exit(main())

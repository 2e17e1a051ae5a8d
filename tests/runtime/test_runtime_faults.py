"""The robot loop against a real `serve` process that stalls (SIGSTOP) and then is killed and
restarted mid-episode: the arm holds within the client's timeout, the loop carries on with new
requests, and no motion is executed or computed twice."""

import collections
import os
import signal
import threading
import time

import pytest

from racer_real.runtime import EpisodeLog, LoopConfig, Outcome, RobotLoop, SafetyConfig, WaypointValidator
from racer_real.runtime.console import Console
from racer_real.runtime.environment import SimEnvironment
from racer_real.runtime.episode_log import read_events
from racer_real.serving import PolicyClient
from racer_real.serving.server import audit_records
from racer_real.station import DrakeStation, load_scenario
from runtime_helpers import SEED, TASK, expert_checkpoint, free_port, spawn_serve, stop_process

TIMEOUT_S = 1.0


class FaultingOperator(Console):
    """An operator who stalls the server before motion 1 (SIGCONT 3 s later) and kills and
    restarts it before motion 3; it types no commands."""

    def __init__(self, start_server):
        self.start_server = start_server
        self.server = start_server(0)
        self.stalled_at = self.killed_at = None
        self.restarter = None

    def poll(self, step):
        if step == 1 and self.stalled_at is None:
            os.kill(self.server.pid, signal.SIGSTOP)
            self.stalled_at = time.perf_counter()
            threading.Timer(3.0, os.kill, (self.server.pid, signal.SIGCONT)).start()
        if step == 3 and self.killed_at is None:
            stop_process(self.server)
            self.killed_at = time.perf_counter()
            self.restarter = threading.Thread(target=lambda: setattr(self, "server", self.start_server(1)))
            self.restarter.start()
        return []


def fixed_checkpoint(folder):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "backend.yaml").write_text("kind: fixed_waypoint\n")  # 848x480, a reachable pose over the table
    return folder


@pytest.mark.skipif(not hasattr(signal, "SIGSTOP"), reason="needs POSIX signals")
@pytest.mark.parametrize("backend", ["fixed_waypoint", pytest.param("scripted_expert", marks=pytest.mark.slow)])
def test_stall_holds_the_arm_and_a_restart_continues_without_a_duplicated_motion(tmp_path, backend):
    """CI runs it against the fixed-waypoint server (starts in ~1 s; the episode ends at the step
    limit); the slow variant runs the full expert episode to success."""
    endpoint = f"tcp://127.0.0.1:{free_port()}"
    ckpt = (expert_checkpoint if backend == "scripted_expert" else fixed_checkpoint)(tmp_path / "ckpt")
    audits = [tmp_path / "audit_0.jsonl", tmp_path / "audit_1.jsonl"]
    operator = FaultingOperator(lambda k: spawn_serve(ckpt, endpoint, "--insecure", "--audit-log", str(audits[k])))
    scenario = load_scenario()
    station = DrakeStation(scenario, task=TASK, seed=SEED)
    try:
        with PolicyClient(endpoint, timeout_s=TIMEOUT_S) as client, \
                EpisodeLog(tmp_path / "logs", TASK, "faults") as log:
            loop = RobotLoop(SimEnvironment(station), client, WaypointValidator(SafetyConfig(workspace=scenario.bounds)),
                             operator, log, LoopConfig(max_steps=12 if backend == "scripted_expert" else 4, max_server_loss_s=120.0, retry_pause_s=0.05))
            client.timeout_s = 30.0  # the first step builds the expert's twin on the server
            client.step(station.observe(), station.variation.goal, "", episode=loop.env.sim_episode())
            client.timeout_s = TIMEOUT_S
            result = loop.run()
    finally:
        if operator.restarter is not None:
            operator.restarter.join(timeout=60)
        stop_process(operator.server)
    if backend == "scripted_expert":
        assert result.outcome is Outcome.SUCCESS and result.success
    else:
        assert result.outcome is Outcome.STEP_LIMIT and result.motions == 4
    events = read_events(log.folder)
    holds = [e for e in events if e["type"] == "hold"]
    assert result.holds == len(holds) >= 2
    # The first hold after the stall came within the client's timeout (plus scheduling slack).
    assert TIMEOUT_S - 0.05 < holds[0]["waited_s"] < TIMEOUT_S + 0.5
    assert all(h["waited_s"] < TIMEOUT_S + 0.5 for h in holds)

    executed = [e["request_id"] for e in events if e["type"] == "step"]
    assert station.arm.motions_executed == result.motions == len(executed) == len(set(executed))
    served = [r["request_id"] for path in audits for r in audit_records(path)]
    assert max(collections.Counter(served).values()) == 1, "a motion was computed twice"
    assert set(executed) <= set(served)
    assert len(audit_records(audits[1])) >= 1, "the restarted server served the rest of the episode"
    # The warm-up step above, and at most the request in flight at the kill, were computed but not executed.
    assert len(served) - len(executed) <= 2

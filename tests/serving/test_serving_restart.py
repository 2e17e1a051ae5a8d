"""`serve` as a real process: killed and restarted mid-episode, and stalled (SIGSTOP). The client
must hold (raise within its timeout), reconnect, and never cause a motion to be computed twice."""

import collections
import json
import os
import signal
import threading
import time

import pytest

from racer_real.serving import PolicyClient, ServerUnavailableError
from racer_real.serving.server import audit_records
from serving_helpers import free_port, make_observation, spawn_serve, stop_process, write_checkpoint

TIMEOUT_S = 1.0


def run_step(client, goal, prev, log):
    """One iteration of a robot loop: observe, ask, 'execute' (record) or hold."""
    try:
        reply = client.step(make_observation(seed=len(log["executed"])), goal, prev)
    except ServerUnavailableError:
        log["held"] += 1
        return prev
    log["executed"].append(reply.request_id)
    return reply.instruction


def test_kill_and_restart_mid_episode_without_duplicated_motion(tmp_path):
    ckpt = write_checkpoint(tmp_path / "ckpt", compute_delay_s=0.2)  # the kill lands while the "model" thinks
    endpoint = f"tcp://127.0.0.1:{free_port()}"
    audits = [tmp_path / "audit_a.jsonl", tmp_path / "audit_b.jsonl"]
    server = spawn_serve(ckpt, endpoint, "--insecure", "--audit-log", str(audits[0]))
    log = {"executed": [], "held": 0}
    prev = ""
    try:
        with PolicyClient(endpoint, timeout_s=TIMEOUT_S) as client:
            for _ in range(20):
                if len(log["executed"]) == 4:
                    break
                prev = run_step(client, "put the apple in the bowl", prev, log)
            assert len(log["executed"]) == 4 and log["held"] == 0

            killer = threading.Timer(0.1, server.kill)
            killer.start()
            t0 = time.perf_counter()
            prev = run_step(client, "put the apple in the bowl", prev, log)
            assert log["held"] == 1 and time.perf_counter() - t0 < TIMEOUT_S + 0.5
            killer.join()
            stop_process(server)

            server = spawn_serve(ckpt, endpoint, "--insecure", "--audit-log", str(audits[1]))
            for _ in range(20):
                if len(log["executed"]) == 8:
                    break
                prev = run_step(client, "put the apple in the bowl", prev, log)
            assert len(log["executed"]) == 8
    finally:
        stop_process(server)
    served = [r["request_id"] for path in audits for r in audit_records(path)]
    first = {r["request_id"] for r in audit_records(audits[0])}
    second = {r["request_id"] for r in audit_records(audits[1])}
    assert max(collections.Counter(served).values()) == 1, "a motion was computed twice"
    assert len(set(log["executed"])) == len(log["executed"]), "a motion was executed twice"
    assert set(log["executed"]) <= set(served)
    assert not first & second
    # At most the one request in flight at the kill was computed and never delivered.
    assert len(served) - len(log["executed"]) <= 1
    assert len(second) == 4


@pytest.mark.skipif(not hasattr(signal, "SIGSTOP"), reason="needs POSIX signals")
def test_stalled_server_makes_the_client_raise_within_the_timeout(tmp_path):
    ckpt = write_checkpoint(tmp_path / "ckpt")
    endpoint = f"tcp://127.0.0.1:{free_port()}"
    audit = tmp_path / "audit.jsonl"
    server = spawn_serve(ckpt, endpoint, "--insecure", "--audit-log", str(audit))
    try:
        with PolicyClient(endpoint, timeout_s=TIMEOUT_S) as client:
            client.step(make_observation(), "g", "")
            os.kill(server.pid, signal.SIGSTOP)
            t0 = time.perf_counter()
            with pytest.raises(ServerUnavailableError):
                client.step(make_observation(), "g", "")
            elapsed = time.perf_counter() - t0
            assert TIMEOUT_S - 0.05 < elapsed < TIMEOUT_S + 0.5
            time.sleep(0.2)  # the stalled request's deadline is long gone when the server wakes
            os.kill(server.pid, signal.SIGCONT)
            client.step(make_observation(), "g", "")
    finally:
        stop_process(server)
    assert len(audit_records(audit)) == 2, "the stalled request must not be computed after its deadline"


def test_serve_stops_cleanly_on_sigterm_and_writes_its_json(tmp_path):
    ckpt = write_checkpoint(tmp_path / "ckpt")
    endpoint = f"tcp://127.0.0.1:{free_port()}"
    server = spawn_serve(ckpt, endpoint, "--insecure", "--json", str(tmp_path / "serve.json"))
    try:
        with PolicyClient(endpoint, timeout_s=5.0) as client:
            client.step(make_observation(), "g", "")
        server.send_signal(signal.SIGTERM)
        assert server.wait(timeout=20) == 0
    finally:
        stop_process(server)
    result = json.loads((tmp_path / "serve.json").read_text())
    assert result["stats"]["steps_served"] == 1 and result["secure"] is False

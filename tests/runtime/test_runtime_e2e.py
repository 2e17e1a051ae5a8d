"""`serve` (scripted expert) in one process, `run --sim` in another, on one twin episode."""

import collections
import json
import subprocess
import sys

import imageio.v3 as iio

from racer_real.runtime.episode_log import read_events
from racer_real.serving.server import audit_records
from runtime_helpers import REPO, SEED, TASK, expert_checkpoint, free_port, spawn_serve, stop_process


def test_serve_and_run_sim_succeed_on_one_twin_episode_with_a_goal_change(tmp_path):
    endpoint = f"tcp://127.0.0.1:{free_port()}"
    audit = tmp_path / "audit.jsonl"
    server = spawn_serve(expert_checkpoint(tmp_path / "ckpt"), endpoint, "--insecure", "--audit-log", str(audit))
    script = tmp_path / "operator.txt"
    # The paper's goal-change test: after the first keyframe the operator changes the goal.
    script.write_text("1 goal No, I changed my mind, put the lemon in the blue bowl instead.\n")
    try:
        run = subprocess.run([sys.executable, "-m", "racer_real.run", "--server", endpoint, "--insecure", "--sim",
                              "--task", TASK, "--seed", str(SEED), "--timeout-s", "30", "--log-dir", str(tmp_path / "logs"),
                              "--operator-script", str(script), "--video", "gif", "--json", str(tmp_path / "run.json")],
                             cwd=REPO, capture_output=True, text=True, timeout=240)
    finally:
        stop_process(server)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    result = json.loads((tmp_path / "run.json").read_text())
    assert result["ok"] and result["successes"] == 1 and result["model_ids"]["backend"] == "scripted_expert"
    episode = result["episode_results"][0]
    assert episode["goal"].startswith("No, I changed my mind, put the lemon")
    assert episode["motions_executed"] == episode["motions"] == episode["requests"] and episode["holds"] == 0
    served = [r["request_id"] for r in audit_records(audit)]
    assert len(served) == episode["motions"] and max(collections.Counter(served).values()) == 1
    assert "step_ms" in result["step_latency_ms"] and "transport_ms" in result["step_latency_ms"]

    events = read_events(episode["log_folder"])
    steps = [e for e in events if e["type"] == "step"]
    assert [e["index"] for e in steps] == list(range(episode["motions"]))
    assert {e["request_id"] for e in steps} == set(served)
    assert any("goal changed" in e["assessment"] for e in steps)
    assert events[-2]["type"] == "final" and events[-1]["type"] == "end" and events[-1]["success"] is True
    video = iio.imread(episode["video"])  # (frames, H, W, 3): one per step + the outcome frame
    assert video.shape[0] == len(steps) + 1 and video.shape[2] == 848

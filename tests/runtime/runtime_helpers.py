"""Helpers of the runtime tests: a scripted-expert checkpoint and `serve` as a child process."""

from __future__ import annotations

import os
import select
import socket
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
TASK = "pick_and_place_fruit"
SEED = 0  # banana -> green tray; the expert succeeds on it in 5 motions


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def expert_checkpoint(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "backend.yaml").write_text("kind: scripted_expert\n")
    return folder


def spawn_serve(checkpoint: Path, endpoint: str, *extra: str, timeout_s: float = 60.0) -> subprocess.Popen:
    """`python -m racer_real.serve` as a child process; returns once it printed its ready line."""
    proc = subprocess.Popen([sys.executable, "-m", "racer_real.serve", "--checkpoint", str(checkpoint),
                             "--bind", endpoint, *extra], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if not select.select([proc.stdout], [], [], max(0.0, deadline - time.monotonic()))[0]:
            continue
        line = proc.stdout.readline()
        if line.startswith("ready"):
            return proc
        if not line and proc.poll() is not None:
            raise RuntimeError(f"serve exited with {proc.returncode}")
    proc.kill()
    raise RuntimeError(f"serve did not get ready within {timeout_s} s")


def stop_process(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.wait(timeout=10)
    if proc.stdout is not None:
        proc.stdout.close()

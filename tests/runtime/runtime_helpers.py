"""Helpers of the runtime tests: a scripted-expert checkpoint and `serve` as a child process."""

from __future__ import annotations

import socket
import subprocess
from pathlib import Path

from racer_real.serving import process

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
    return process.spawn_serve(checkpoint, endpoint, *extra, timeout_s=timeout_s, stderr=subprocess.DEVNULL, cwd=REPO)


def stop_process(proc: subprocess.Popen) -> None:
    process.stop_serve(proc, timeout_s=10)
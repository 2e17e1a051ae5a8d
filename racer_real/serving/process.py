"""`python -m racer_real.serve` as a child process: start it, wait for its ready line, stop it.

Used by `evaluate` (one server per model variant) and by the tests that kill and restart servers.
"""

from __future__ import annotations

import os
import select
import subprocess
import sys
import time
from pathlib import Path

from racer_real.errors import RacerError


def spawn_serve(checkpoint: str | Path, endpoint: str, *extra: str, timeout_s: float = 60.0,
                stderr=subprocess.DEVNULL, cwd: str | Path | None = None) -> subprocess.Popen:
    """Start `serve --checkpoint CHECKPOINT --bind ENDPOINT EXTRA...`; returns once it printed `ready`."""
    proc = subprocess.Popen([sys.executable, "-m", "racer_real.serve", "--checkpoint", str(checkpoint),
                             "--bind", endpoint, *extra], cwd=cwd, stdout=subprocess.PIPE, stderr=stderr,
                            text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        # select first: a server that hangs before printing must not block us past the deadline
        if not select.select([proc.stdout], [], [], max(0.0, deadline - time.monotonic()))[0]:
            continue
        line = proc.stdout.readline()
        if line.startswith("ready"):
            return proc
        if not line and proc.poll() is not None:
            raise RacerError(f"serve --checkpoint {checkpoint} exited with {proc.returncode} "
                             f"{_stderr_tail(proc, stderr)}".strip())
    proc.kill()
    raise RacerError(f"serve --checkpoint {checkpoint} did not get ready within {timeout_s} s")


def _stderr_tail(proc: subprocess.Popen, stderr) -> str:
    """What the dead server said: its piped stderr, or the last lines of the file it wrote to."""
    if stderr is subprocess.PIPE:
        return proc.stderr.read()
    name = getattr(stderr, "name", None)
    if not isinstance(name, str) or not Path(name).is_file():
        return ""
    lines = [line for line in Path(name).read_text(errors="replace").splitlines() if line.strip()]
    return "\n".join(lines[-5:]) + f"\n(its log: {name})"


def stop_serve(proc: subprocess.Popen, graceful: bool = False, timeout_s: float = 20.0) -> None:
    """Stop a server started by `spawn_serve` (SIGTERM first when `graceful`) and close its pipes."""
    if proc.poll() is None:
        if graceful:
            proc.terminate()
            try:
                proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                proc.kill()
        else:
            proc.kill()
    proc.wait(timeout=timeout_s)
    for stream in (proc.stdout, proc.stderr):
        if stream is not None:
            stream.close()

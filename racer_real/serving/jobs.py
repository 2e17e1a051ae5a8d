"""Fine-tuning jobs on the server machine: `python -m racer_real.finetune --from-sim DIR STORE --out DIR`
as a child process, its progress followed from its output.

Progress: every stdout/stderr line that is a JSON object becomes the job's latest `progress`
(the finetune command's ``--json``-style records: step, total, loss, ...); otherwise a tqdm bar's
``NN%|`` gives a `fraction`. The last 50 lines are kept for the error report. When the process
exits with 0 and its ``--out`` folder holds a ``backend.yaml``, the job succeeded and
`on_success(out_dir)` runs (the admin service switches the model when asked to).
"""

from __future__ import annotations

import collections
import dataclasses
import json
import logging
import re
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Callable

from racer_real.errors import ConfigError

logger = logging.getLogger(__name__)

DEFAULT_COMMAND = (sys.executable, "-m", "racer_real.finetune", "--from-sim", "{from_sim}", "{store}",
                   "--out", "{out}", "--json", "{json}")
_TQDM = re.compile(r"(\d{1,3})%\|")
PLACEHOLDERS = ("{from_sim}", "{store}", "{out}", "{json}")


def check_command(command: tuple[str, ...]) -> tuple[str, ...]:
    missing = [k for k in ("{store}", "{out}") if not any(k in part for part in command)]
    if missing:
        raise ConfigError(f"the fine-tune command {list(command)} must contain {missing}")
    return tuple(command)


@dataclasses.dataclass
class Job:
    job_id: str
    store: str
    from_sim: str
    out: str
    switch_on_finish: bool
    state: str = "running"  # running, succeeded, failed, cancelled
    progress: dict = dataclasses.field(default_factory=dict)
    returncode: int | None = None
    message: str = ""
    started_s: float = dataclasses.field(default_factory=time.time)
    finished_s: float | None = None
    switched: bool = False

    def public(self) -> dict:
        d = dataclasses.asdict(self)
        d["elapsed_s"] = round((self.finished_s or time.time()) - self.started_s, 2)
        return d


class JobRunner:
    """Runs one fine-tuning job at a time under ``root/jobs/<id>/``."""

    def __init__(self, root: str | Path, command: tuple[str, ...] = DEFAULT_COMMAND):
        self.root = Path(root) / "jobs"
        self.root.mkdir(parents=True, exist_ok=True)
        self.command = check_command(command)
        self.jobs: dict[str, Job] = {}
        self._procs: dict[str, subprocess.Popen] = {}
        self._lock = threading.Lock()

    def running(self) -> Job | None:
        return next((j for j in self.jobs.values() if j.state == "running"), None)

    def start(self, store: str, from_sim: str, switch_on_finish: bool,
              on_success: Callable[[Job], None]) -> Job:
        with self._lock:
            if self.running() is not None:
                raise ConfigError(f"job {self.running().job_id} is still running: wait for it or cancel it")
            job_id = time.strftime("%Y%m%d-%H%M%S") + f"-{len(self.jobs):03d}"
            folder = self.root / job_id
            folder.mkdir(parents=True)
            job = Job(job_id=job_id, store=store, from_sim=from_sim, out=str(folder / "checkpoint"),
                      switch_on_finish=switch_on_finish)
            values = {"{from_sim}": from_sim, "{store}": store, "{out}": job.out, "{json}": str(folder / "result.json")}
            argv = []
            for part in self.command:
                for key, value in values.items():
                    part = part.replace(key, value)
                argv.append(part)
            proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
                                    cwd=folder)
            self.jobs[job_id], self._procs[job_id] = job, proc
        logger.info("fine-tune job %s: %s", job_id, " ".join(argv))
        threading.Thread(target=self._follow, args=(job, proc, folder, on_success), name=f"racer-job-{job_id}",
                         daemon=True).start()
        return job

    def _follow(self, job: Job, proc: subprocess.Popen, folder: Path, on_success) -> None:
        tail: collections.deque[str] = collections.deque(maxlen=50)
        with open(folder / "output.log", "w") as log:
            for line in proc.stdout:
                log.write(line)
                log.flush()
                line = line.strip()
                tail.append(line)
                self._parse_progress(job, line)
        job.returncode = proc.wait()
        job.finished_s = time.time()
        if job.state == "cancelled":
            return
        if job.returncode == 0 and (Path(job.out) / "backend.yaml").is_file():
            job.state, job.message = "succeeded", f"checkpoint at {job.out}"
            try:
                on_success(job)
            except Exception as e:  # a checkpoint that fails to load must not kill the follower thread
                logger.exception("job %s: post-processing failed", job.job_id)
                job.message += f"; switching to it failed: {e}"
        else:
            why = f"exit status {job.returncode}" if job.returncode else f"no backend.yaml in {job.out}"
            job.state, job.message = "failed", f"{why}; last output: " + " | ".join(list(tail)[-5:])
        logger.info("job %s %s: %s", job.job_id, job.state, job.message)

    @staticmethod
    def _parse_progress(job: Job, line: str) -> None:
        if line.startswith("{"):
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                return
            if isinstance(record, dict):
                job.progress = {k: v for k, v in record.items() if isinstance(v, (int, float, str, bool))}
                return
        match = _TQDM.findall(line)
        if match:
            job.progress = {**job.progress, "fraction": int(match[-1]) / 100}

    def cancel(self, job_id: str) -> Job:
        job = self.jobs[job_id]
        proc = self._procs.get(job_id)
        if job.state == "running" and proc is not None:
            job.state = "cancelled"
            proc.terminate()
        return job

    def close(self) -> None:
        for job_id, job in self.jobs.items():
            if job.state == "running":
                self.cancel(job_id)

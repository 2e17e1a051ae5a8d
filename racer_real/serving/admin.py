"""Remote few-shot fine-tuning through the policy server: uploads, fine-tune jobs, model switches.

Message types (each answered by ``{"type": "admin_reply", "result": {...}}`` or an ``error``):

| type | fields | result |
|---|---|---|
| `upload_begin` | `sha256`, `size`, `name` | `received` (bytes the server has), `max_chunk_bytes`, `complete` |
| `upload_chunk` (+1 raw part) | `upload`, `offset`, `chunk_sha256` | `received` |
| `upload_commit` | `upload` | `store` (where it was unpacked) |
| `job_start` | `upload`, `switch_on_finish` (bool) | the job (`job_id`, `state`, `progress`, ...) |
| `job_status` / `job_cancel` | `job` | the job |
| `model_switch` | `job` (its checkpoint) or `checkpoint: "initial"` | `state: switching` (poll `model_status`) |
| `model_rollback` | — | the model state: back to the previous model, kept loaded |
| `model_status` | — | `current`, `previous` (checkpoint folders), `model_ids`, `switching`, `error` |

Only authenticated clients get in: the server must run with CURVE keys, and when `admin_clients`
is given, the client's key name must be in it. A plaintext server refuses every one of these.
"""

from __future__ import annotations

import logging
import threading
from pathlib import Path

from racer_real.errors import ConfigError
from racer_real.serving import protocol as p
from racer_real.serving.backend import load_backend
from racer_real.serving.fields import ErrorCode, Fields, RequestError, part_buffer
from racer_real.serving.jobs import DEFAULT_COMMAND, Job, JobRunner
from racer_real.serving.upload import UploadReceiver

logger = logging.getLogger(__name__)

PART_COUNTS = {"upload_begin": 1, "upload_chunk": 2, "upload_commit": 1, "job_start": 1, "job_status": 1,
               "job_cancel": 1, "model_switch": 1, "model_rollback": 1, "model_status": 1}


class AdminService:
    """Owns the uploads, jobs and model slots of one `PolicyServer` (which calls `attach`)."""

    part_counts = PART_COUNTS

    def __init__(self, workdir: str | Path, checkpoint_dir: str | Path, admin_clients: tuple[str, ...] | None = None,
                 finetune_command: tuple[str, ...] = DEFAULT_COMMAND, max_chunk_bytes: int = 1 << 20):
        self.workdir = Path(workdir)
        self.uploads = UploadReceiver(self.workdir)
        self.jobs = JobRunner(self.workdir, finetune_command)
        self.admin_clients = None if admin_clients is None else frozenset(admin_clients)
        self.initial = str(Path(checkpoint_dir).resolve())
        self.current, self.previous = self.initial, None  # checkpoint folders
        self._previous_backend = None  # kept loaded, so a rollback is instant and cannot fail to load
        self._max_chunk = max_chunk_bytes
        self._server = None
        self._switch_lock = threading.Lock()
        self._switching: str | None = None
        self._switch_error = ""

    def attach(self, server) -> None:
        self._server = server
        # Leave room for the chunk header: a frame beyond ZMQ_MAXMSGSIZE drops the connection.
        frame_limit = server.config.max_frame_bytes or 2 * max(server._limits.depth_bytes, server._limits.max_header_bytes)
        self._max_chunk = min(self._max_chunk, frame_limit // 2)

    # ------------------------------------------------------------------------ dispatch
    def handle(self, request: p.AdminRequest, client: str, authenticated: bool) -> list[bytes]:
        rid = request.request_id
        try:
            if not authenticated:
                raise RequestError(ErrorCode.UNAUTHORIZED, "uploads, fine-tuning and model switches need an "
                                   "authenticated client: start `serve` with --keys (CURVE)", "type", rid)
            if self.admin_clients is not None and client not in self.admin_clients:
                raise RequestError(ErrorCode.UNAUTHORIZED, f"client {client!r} is not an admin of this server "
                                   f"(--admin-clients)", "type", rid)
            result = getattr(self, "_" + request.kind)(Fields(request.header, request_id=rid), request, rid)
        except RequestError as err:
            extra = {"expected_offset": err.expected_offset} if hasattr(err, "expected_offset") else {}
            return p.encode_error(err.code, err.message, rid, err.field, **extra)
        except (ConfigError, OSError) as e:
            return p.encode_error(ErrorCode.CONFLICT, str(e), rid)
        logger.info("%s from %s: %s", request.kind, client, {k: v for k, v in result.items() if k != "progress"})
        return [p.pack({"v": p.PROTOCOL_VERSION, "type": "admin_reply", "id": rid, "result": result})]

    # ------------------------------------------------------------------------ uploads
    def _upload_begin(self, f: Fields, request, rid) -> dict:
        state = self.uploads.begin(f.text("sha256", 64), f.get("size", (int,)), f.text("name", 64), rid)
        return {**state, "max_chunk_bytes": self._max_chunk}

    def _upload_chunk(self, f: Fields, request, rid) -> dict:
        data = part_buffer(request.frames[0])
        if data.nbytes > self._max_chunk:
            raise RequestError(ErrorCode.OVERSIZED, f"chunk of {data.nbytes} bytes, the limit is {self._max_chunk}",
                               "data", rid)
        return self.uploads.chunk(f.text("upload", 64), f.get("offset", (int,)), f.text("chunk_sha256", 64), data, rid)

    def _upload_commit(self, f: Fields, request, rid) -> dict:
        return self.uploads.commit(f.text("upload", 64), rid)

    # ------------------------------------------------------------------------ jobs
    def _job(self, f: Fields, rid) -> Job:
        job_id = f.text("job", 64)
        if job_id not in self.jobs.jobs:
            raise RequestError(ErrorCode.NOT_FOUND, f"no job {job_id!r}; jobs: {sorted(self.jobs.jobs)}", "job", rid)
        return self.jobs.jobs[job_id]

    def _job_start(self, f: Fields, request, rid) -> dict:
        store = self.uploads.store_path(f.text("upload", 64))
        if not store.is_dir():
            raise RequestError(ErrorCode.NOT_FOUND, "no committed upload with that sha256: upload it first", "upload", rid)
        switch = bool(f.get("switch_on_finish", (bool,), optional=True))
        return self.jobs.start(str(store), self.initial, switch, self._on_job_success).public()

    def _job_status(self, f: Fields, request, rid) -> dict:
        return self._job(f, rid).public()

    def _job_cancel(self, f: Fields, request, rid) -> dict:
        return self.jobs.cancel(self._job(f, rid).job_id).public()

    def _on_job_success(self, job: Job) -> None:
        if job.switch_on_finish:
            self.switch(job.out)
            job.switched = True

    # ------------------------------------------------------------------------ models
    def switch(self, checkpoint: str) -> None:
        """Load `checkpoint` and serve it; the model it replaces is kept loaded for `rollback`."""
        with self._switch_lock:
            self._switching, self._switch_error = checkpoint, ""
            try:
                from racer_real.serving.server import swap_backend

                new = load_backend(checkpoint)
                old = swap_backend(self._server, new)
            except Exception as e:  # the server keeps serving the current model
                self._switch_error = f"{type(e).__name__}: {e}"
                logger.error("switching to %s failed: %s", checkpoint, self._switch_error)
                raise
            finally:
                self._switching = None
            if self._previous_backend is not None:
                self._previous_backend.close()
            self._previous_backend, self.previous, self.current = old, self.current, str(checkpoint)

    def _model_switch(self, f: Fields, request, rid) -> dict:
        if f.get("checkpoint", (str,), optional=True) == "initial":
            target = self.initial
        else:
            job = self._job(f, rid)
            if job.state != "succeeded":
                raise RequestError(ErrorCode.CONFLICT, f"job {job.job_id} is {job.state}, not succeeded", "job", rid)
            target = job.out
        if self._switching is not None:
            raise RequestError(ErrorCode.CONFLICT, f"already switching to {self._switching}", "job", rid)
        threading.Thread(target=self._switch_quietly, args=(target,), name="racer-model-switch", daemon=True).start()
        return {**self._model_status(f, request, rid), "state": "switching", "target": target}

    def _switch_quietly(self, target: str) -> None:
        try:
            self.switch(target)
        except Exception:  # recorded in _switch_error, reported by model_status
            pass

    def _model_rollback(self, f: Fields, request, rid) -> dict:
        from racer_real.serving.server import swap_backend

        with self._switch_lock:
            if self._previous_backend is None:
                raise RequestError(ErrorCode.CONFLICT, "there is no previous model to roll back to", "", rid)
            old = swap_backend(self._server, self._previous_backend)
            self._previous_backend = old
            self.current, self.previous = self.previous, self.current
        return self._model_status(f, request, rid)

    def _model_status(self, f: Fields, request, rid) -> dict:
        return {"current": self.current, "previous": self.previous, "switching": self._switching,
                "error": self._switch_error, "model_ids": self._server._info["model_ids"]}

    def close(self) -> None:
        self.jobs.close()
        if self._previous_backend is not None:
            self._previous_backend.close()
            self._previous_backend = None

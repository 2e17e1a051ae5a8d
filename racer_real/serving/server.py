"""The policy server: a ZMQ ROUTER socket in front of one `PolicyBackend`.

Two threads. The *frontend* owns the ROUTER socket: it validates every request, answers
handshakes, pings and bad requests at once (even while the model is busy), and queues valid
steps. The *worker* calls the backend one step at a time, skipping steps whose deadline passed,
and hands the reply back to the frontend over an inproc socket (ZMQ sockets are not thread-safe,
so only the frontend touches the ROUTER). Every served motion is appended to an optional audit
log (JSON lines: which client, which request id, which waypoint).
"""

from __future__ import annotations

import collections
import dataclasses
import ipaddress
import json
import logging
import queue
import secrets
import threading
import time
import traceback
from pathlib import Path

import zmq

from racer_real.errors import ConfigError
from racer_real.serving import protocol as p
from racer_real.serving.backend import PolicyBackend
from racer_real.serving.keys import ServerKeys

logger = logging.getLogger(__name__)

_POLL_MS = 100  # how often the threads look at the stop flag


def is_loopback_endpoint(endpoint: str) -> bool:
    """True for ipc://, inproc:// and tcp:// on 127.0.0.0/8, ::1 or localhost."""
    scheme, _, rest = endpoint.partition("://")
    if scheme in ("ipc", "inproc"):
        return True
    if scheme != "tcp":
        return False
    host = rest.rsplit(":", 1)[0].strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclasses.dataclass(frozen=True, kw_only=True)
class ServerConfig:
    bind: str  # e.g. tcp://0.0.0.0:5555; tcp://127.0.0.1:5555 for loopback only
    max_queue: int = 8  # steps waiting for the backend; beyond that a client gets `busy`
    max_sessions: int = 256  # handshakes remembered (oldest forgotten first)
    max_seen_ids: int = 65536  # request ids remembered to refuse duplicates
    # ZMQ_MAXMSGSIZE per frame; a bigger frame makes libzmq drop the connection without a reply.
    # None = twice the largest legitimate frame, so moderately oversized frames get a structured error.
    max_frame_bytes: int | None = None
    rcvhwm: int = 16  # messages queued per client connection
    heartbeat_ivl_ms: int = 1000  # ZMTP heartbeats: libzmq drops dead client connections
    heartbeat_timeout_ms: int = 5000
    handshake_ivl_ms: int = 5000  # an unauthenticated connection is dropped after this
    audit_log: str | None = None  # JSON-lines file of every served step

    def __post_init__(self):
        if "://" not in self.bind:
            raise ConfigError(f"bind endpoint {self.bind!r} needs a transport, e.g. tcp://0.0.0.0:5555")
        if min(self.max_queue, self.max_sessions, self.max_seen_ids, self.rcvhwm) < 1:
            raise ConfigError("max_queue, max_sessions, max_seen_ids and rcvhwm must be >= 1")


@dataclasses.dataclass
class _Job:
    identity: bytes
    request: p.StepRequest
    client: str
    t_received: float  # perf_counter
    decode_ms: float


class PolicyServer:
    """Serves `backend` on `config.bind`; CURVE with `keys`, plaintext only on loopback when `keys` is None."""

    def __init__(self, backend: PolicyBackend, config: ServerConfig, keys: ServerKeys | None = None,
                 context: zmq.Context | None = None, admin=None):
        if keys is None and not is_loopback_endpoint(config.bind):
            raise ConfigError(f"refusing to serve {config.bind} without CURVE keys: unencrypted, "
                              "unauthenticated serving is allowed only on loopback; pass keys (create them "
                              "with `python -m racer_real.keys create server`) or bind tcp://127.0.0.1:PORT")
        self.backend, self.config, self.keys = backend, config, keys
        self.admin = admin  # serving.admin.AdminService: uploads, fine-tuning jobs, model switches (optional)
        self._backend_lock = threading.Lock()  # the worker steps the backend; swap_backend replaces it
        info = p.validate_handshake_info(backend.handshake_info())
        self._info = info
        self._limits = p.Limits(camera_width_px=info["camera"]["width_px"],
                                camera_height_px=info["camera"]["height_px"])
        if admin is not None:
            admin.attach(self)
        self._own_context = context is None
        self._context = context or zmq.Context()
        self.server_id = secrets.token_hex(8)
        self._stop = threading.Event()
        self._jobs: queue.Queue[_Job] = queue.Queue(maxsize=config.max_queue)
        self._sessions: collections.OrderedDict[str, str] = collections.OrderedDict()  # session -> client
        self._seen_ids: collections.OrderedDict[str, None] = collections.OrderedDict()
        self._reply_endpoint = f"inproc://racer-serving-replies-{self.server_id}"
        self._threads: list[threading.Thread] = []
        self._auth = None
        self._router = None
        self._replies = None
        self.endpoint = ""
        self.stats = collections.Counter()  # steps_served, errors.<code>, handshakes, pings

    # ------------------------------------------------------------------------------ lifecycle
    def start(self) -> "PolicyServer":
        router = self._context.socket(zmq.ROUTER)
        router.linger = 0
        router.router_mandatory = True  # unroutable replies (client gone) raise instead of vanishing
        router.rcvhwm = self.config.rcvhwm
        max_frame = self.config.max_frame_bytes or 2 * max(self._limits.depth_bytes, self._limits.max_header_bytes)
        router.setsockopt(zmq.MAXMSGSIZE, max_frame)
        router.setsockopt(zmq.HEARTBEAT_IVL, self.config.heartbeat_ivl_ms)
        router.setsockopt(zmq.HEARTBEAT_TIMEOUT, self.config.heartbeat_timeout_ms)
        router.setsockopt(zmq.HANDSHAKE_IVL, self.config.handshake_ivl_ms)
        if self.keys is not None:
            self._auth = self.keys.start_authenticator(self._context)
            self.keys.apply(router)
        try:
            router.bind(self.config.bind)
        except zmq.ZMQError as e:
            router.close()
            self._stop_auth()
            if self._own_context:
                self._context.term()
            raise ConfigError(f"cannot bind {self.config.bind}: {e}; is another server running there?") from None
        self.endpoint = router.getsockopt_string(zmq.LAST_ENDPOINT)
        self._router = router
        self._replies = self._context.socket(zmq.PULL)
        self._replies.linger = 0
        self._replies.bind(self._reply_endpoint)
        self._threads = [threading.Thread(target=self._frontend, name="racer-serve-frontend", daemon=True),
                         threading.Thread(target=self._worker, name="racer-serve-worker", daemon=True)]
        for t in self._threads:
            t.start()
        logger.info("serving %s on %s (%s)", self._info["model_ids"], self.endpoint,
                    "CURVE" if self.keys else "plaintext, loopback")
        return self

    def stop(self) -> None:
        """Stop both threads, close the sockets, the authenticator and the backend; safe to call twice."""
        if self._stop.is_set():
            return
        self._stop.set()
        for t in self._threads:
            t.join(timeout=10)
        self._threads = []
        for s in (self._router, self._replies):
            if s is not None:
                s.close(linger=0)
        self._router = self._replies = None
        self._stop_auth()
        if self.admin is not None:
            self.admin.close()
        self.backend.close()
        if self._own_context:
            self._context.term()

    def _stop_auth(self) -> None:
        if self._auth is not None:
            self._auth.stop()
            self._auth = None

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    # ------------------------------------------------------------------------------ frontend
    def _frontend(self) -> None:
        poller = zmq.Poller()
        poller.register(self._router, zmq.POLLIN)
        poller.register(self._replies, zmq.POLLIN)
        while not self._stop.is_set():
            ready = dict(poller.poll(_POLL_MS))
            if self._replies in ready:
                while True:
                    try:
                        frames = self._replies.recv_multipart(zmq.NOBLOCK, copy=False)
                    except zmq.Again:
                        break
                    self._send(frames[0].bytes, frames[1:])
            if self._router in ready:
                for _ in range(64):  # bounded, so replies are forwarded between bursts
                    try:
                        frames = self._router.recv_multipart(zmq.NOBLOCK, copy=False)
                    except zmq.Again:
                        break
                    try:
                        self._handle(frames)
                    except Exception as e:  # a bug here must not stop the frontend: answer and go on
                        logger.exception("internal error on a request")
                        self._send(frames[0].bytes, p.encode_error(p.ErrorCode.INTERNAL_ERROR, repr(e)[:500]))

    def _send(self, identity: bytes, parts: list) -> None:
        try:
            self._router.send_multipart([identity, *parts], zmq.NOBLOCK, copy=False)
        except zmq.ZMQError as e:  # EHOSTUNREACH: the client left; EAGAIN: it stopped reading
            logger.warning("dropping a reply to a client that is gone or not reading: %s", e)

    def _error(self, identity: bytes, err: p.RequestError) -> None:
        self.stats[f"errors.{err.code.value}"] += 1
        logger.info("refused request %r: %s (%s)", err.request_id, err.message, err.field)
        self._send(identity, p.encode_error(err.code, err.message, err.request_id, err.field))

    def _client_name(self, part) -> str:
        if self.keys is None:
            return "loopback"
        try:
            user = part.get("User-Id")
        except zmq.ZMQError:
            return "?"
        return self.keys.client_names.get(user.encode() if isinstance(user, str) else user, str(user))

    def _handle(self, frames: list) -> None:
        t0 = time.perf_counter()
        identity, parts = frames[0].bytes, frames[1:]
        try:
            request = p.decode_request(parts, self._limits, self.admin.part_counts if self.admin else None)
            client = self._client_name(parts[0])
            if isinstance(request, p.AdminRequest):
                self._send(identity, self.admin.handle(request, client, authenticated=self.keys is not None))
            elif isinstance(request, p.Hello):
                self._welcome(identity, request, client)
            elif isinstance(request, p.Ping):
                self.stats["pings"] += 1
                stats = {"steps_served": self.stats["steps_served"], "queue_depth": self._jobs.qsize()}
                self._send(identity, p.encode_pong(request.request_id, self.server_id, time.time(), stats))
            else:
                self._enqueue(identity, request, client, t0)
        except p.RequestError as err:
            self._error(identity, err)

    def _welcome(self, identity: bytes, hello: p.Hello, client: str) -> None:
        session = secrets.token_hex(8)
        self._sessions[session] = client
        while len(self._sessions) > self.config.max_sessions:
            self._sessions.popitem(last=False)
        self.stats["handshakes"] += 1
        logger.info("handshake from %s (%s), session %s", client, hello.client_name, session)
        self._send(identity, p.encode_welcome(hello.request_id, self.server_id, session, time.time(), self._info))

    def _enqueue(self, identity: bytes, request: p.StepRequest, client: str, t0: float) -> None:
        rid = request.request_id
        if self._sessions.get(request.session) != client:
            raise p.RequestError(p.ErrorCode.UNKNOWN_SESSION, "no handshake for this session on this server "
                                 "(it restarted?): handshake again, re-observe and send a new request", "session", rid)
        if rid in self._seen_ids:
            raise p.RequestError(p.ErrorCode.DUPLICATE_REQUEST, "this request id was received before; a motion is "
                                 "never computed twice: re-observe and send a new request id", "id", rid)
        self._seen_ids[rid] = None
        while len(self._seen_ids) > self.config.max_seen_ids:
            self._seen_ids.popitem(last=False)
        if request.deadline_s < time.time():
            raise p.RequestError(p.ErrorCode.DEADLINE_EXPIRED, "the deadline had passed on arrival (check the "
                                 "clock offset or raise the client timeout)", "deadline_s", rid)
        job = _Job(identity=identity, request=request, client=client, t_received=t0,
                   decode_ms=(time.perf_counter() - t0) * 1e3)
        try:
            self._jobs.put_nowait(job)
        except queue.Full:
            raise p.RequestError(p.ErrorCode.BUSY, f"{self.config.max_queue} steps are already waiting for the "
                                 "backend: retry later with a new observation", "", rid) from None

    # ------------------------------------------------------------------------------ worker
    def _worker(self) -> None:
        push = self._context.socket(zmq.PUSH)
        push.linger = 0
        push.connect(self._reply_endpoint)
        audit = open(self.config.audit_log, "a", buffering=1) if self.config.audit_log else None
        try:
            while not self._stop.is_set():
                try:
                    job = self._jobs.get(timeout=_POLL_MS / 1e3)
                except queue.Empty:
                    continue
                try:
                    parts = self._run(job, audit)
                except Exception as e:  # e.g. a reply that cannot be encoded: answer and go on
                    logger.exception("internal error on request %s", job.request.request_id)
                    parts = p.encode_error(p.ErrorCode.INTERNAL_ERROR, repr(e)[:500], job.request.request_id)
                push.send_multipart([job.identity, *parts])
        finally:
            push.close(linger=0)
            if audit is not None:
                audit.close()

    def _run(self, job: _Job, audit) -> list[bytes]:
        request, rid = job.request, job.request.request_id
        t_start = time.perf_counter()
        if request.deadline_s < time.time():
            self.stats["errors.deadline_expired"] += 1
            return p.encode_error(p.ErrorCode.DEADLINE_EXPIRED, "the deadline passed while the step waited for "
                                  "the backend; nothing was computed", rid, "deadline_s")
        try:
            with self._backend_lock:
                reply = self.backend.step(request)
            if not isinstance(reply, p.StepReply):
                raise TypeError(f"{type(self.backend).__name__}.step returned {type(reply).__name__}, not StepReply")
        except Exception as e:  # the backend's bug must not take the server down: report it to the client
            self.stats["errors.backend_error"] += 1
            logger.exception("backend failed on request %s", rid)
            tb = traceback.format_exc(limit=8)[-4000:]
            return p.encode_error(p.ErrorCode.BACKEND_ERROR, f"{type(e).__name__}: {e}", rid, traceback=tb)
        t_end = time.perf_counter()
        timings = {**reply.timings_ms, "decode_ms": job.decode_ms, "queue_ms": (t_start - job.t_received) * 1e3
                   - job.decode_ms, "backend_ms": (t_end - t_start) * 1e3, "server_ms": (t_end - job.t_received) * 1e3}
        reply = dataclasses.replace(reply, request_id=rid, timings_ms=timings)
        parts = p.encode_step_reply(reply)  # before counting: a reply that cannot be sent is no motion
        self.stats["steps_served"] += 1
        if audit is not None:
            audit.write(json.dumps({"time_s": time.time(), "server_id": self.server_id, "client": job.client,
                                    "session": request.session, "request_id": rid,
                                    "operator_instruction": request.operator_instruction,
                                    "instruction": reply.instruction, "ask_for_help": reply.ask_for_help,
                                    "waypoint": None if reply.waypoint is None else reply.waypoint.to_array().tolist(),
                                    "backend_ms": timings["backend_ms"]}) + "\n")
        return parts


def swap_backend(server: PolicyServer, backend: PolicyBackend) -> PolicyBackend:
    """Serve `backend` from the next step on; returns the one it replaces (not closed). The new
    backend must accept the same camera size, since clients' handshakes promised it."""
    info = p.validate_handshake_info(backend.handshake_info())
    size = (info["camera"]["width_px"], info["camera"]["height_px"])
    if size != (server._limits.camera_width_px, server._limits.camera_height_px):
        raise ConfigError(f"the new model expects {size[0]}x{size[1]} images, this server promised "
                          f"{server._limits.camera_width_px}x{server._limits.camera_height_px}: restart `serve` with it")
    with server._backend_lock:
        old, server.backend, server._info = server.backend, backend, info
    logger.info("now serving %s (was %s)", info["model_ids"], old.handshake_info().get("model_ids"))
    return old


def audit_records(path: str | Path) -> list[dict]:
    """Read an audit log; a torn last line (the server was killed mid-write) is skipped."""
    records = []
    for line in Path(path).read_text().splitlines():
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return records

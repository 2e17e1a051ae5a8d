"""The robot-side client of the policy server: a DEALER socket with Lazy-Pirate reconnects.

Rules it keeps, because a motion command must never happen twice or late:
- every wait has a timeout, and LINGER is 0, so a dead server never blocks the robot loop;
- on a timeout the socket is thrown away (stale replies die with it) and `ServerUnavailableError`
  is raised; the next call opens a new socket and handshakes again;
- a motion request is never resent: after any failure the caller re-observes and calls `step`
  again, which sends a new request id; replies whose id is not the pending one are dropped;
- each step carries a deadline in the server's clock (offset measured in the handshake), so a
  server that only gets to a request after the client gave up does not compute it.
"""

from __future__ import annotations

import logging
import time
import uuid

import zmq
from zmq.utils.monitor import recv_monitor_message

from racer_real.contracts import Observation
from racer_real.errors import ConfigError, ProtocolError
from racer_real.serving import protocol as p
from racer_real.serving.errors import (AuthenticationError, ServerRejectedError, ServerUnavailableError,
                                       SessionLostError)
from racer_real.serving.keys import ClientKeys

logger = logging.getLogger(__name__)

_HANDSHAKE_FAILURES = {
    zmq.EVENT_HANDSHAKE_FAILED_AUTH: "the server refused this client's key (not in its authorized_clients)",
    zmq.EVENT_HANDSHAKE_FAILED_PROTOCOL: "security handshake failed (the server wants CURVE keys and this "
                                         "client has none, or the other way round)",
    zmq.EVENT_HANDSHAKE_FAILED_NO_DETAIL: "security handshake failed (wrong server public key?)",
}


class PolicyClient:
    """Talks to one policy server. Not thread-safe: one robot loop owns it.

    `keys=None` is plaintext (the server allows that only on loopback). `timeout_s` bounds every
    public call, handshake and reconnect included.
    """

    def __init__(self, endpoint: str, keys: ClientKeys | None = None, timeout_s: float = 5.0, *,
                 name: str = "robot", heartbeat_interval_s: float = 2.0, context: zmq.Context | None = None):
        if timeout_s <= 0 or heartbeat_interval_s <= 0:
            raise ConfigError(f"timeout_s and heartbeat_interval_s must be > 0, got {timeout_s}, {heartbeat_interval_s}")
        self.endpoint, self.keys, self.timeout_s, self.name = endpoint, keys, timeout_s, name
        self.heartbeat_interval_s = heartbeat_interval_s
        self._own_context = context is None
        self._context = context or zmq.Context()
        self._socket: zmq.Socket | None = None
        self._monitor: zmq.Socket | None = None
        self.server_info: p.ServerInfo | None = None
        self._clock_offset_s = 0.0  # server time.time() - ours
        self._last_contact = 0.0  # perf_counter of the last reply
        self.stale_replies_dropped = 0

    # ---------------------------------------------------------------------------- socket handling
    def _connect(self) -> zmq.Socket:
        if self._socket is None:
            s = self._context.socket(zmq.DEALER)
            s.linger = 0
            s.sndhwm = s.rcvhwm = 4
            s.setsockopt(zmq.HEARTBEAT_IVL, 1000)
            s.setsockopt(zmq.HEARTBEAT_TIMEOUT, 3000)
            s.setsockopt(zmq.RECONNECT_IVL, 100)
            s.setsockopt(zmq.RECONNECT_IVL_MAX, 1000)
            if self.keys is not None:
                self.keys.apply(s)
            self._monitor = s.get_monitor_socket(sum(_HANDSHAKE_FAILURES))
            s.connect(self.endpoint)
            self._socket = s
        return self._socket

    def _reset(self) -> None:
        """Lazy Pirate: drop the socket (and any reply still on its way) and the session."""
        if self._socket is not None:
            self._socket.disable_monitor()
            self._monitor.close(linger=0)
            self._socket.close(linger=0)
        self._socket = self._monitor = None
        self.server_info = None

    def close(self) -> None:
        self._reset()
        if self._own_context:
            self._context.term()
            self._own_context = False  # close() twice is harmless

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _request(self, parts: list, request_id: str, deadline: float) -> dict:
        """Send once and wait for the reply to `request_id` until `deadline` (perf_counter)."""
        s = self._connect()
        try:
            s.send_multipart(parts, zmq.NOBLOCK, copy=False)
        except zmq.Again:
            self._reset()
            raise ServerUnavailableError(f"cannot queue a request to {self.endpoint}: the server has not read "
                                         "earlier ones; hold the arm and retry with a new observation") from None
        poller = zmq.Poller()
        poller.register(s, zmq.POLLIN)
        poller.register(self._monitor, zmq.POLLIN)
        while True:
            wait_ms = (deadline - time.perf_counter()) * 1e3
            if wait_ms <= 0:
                self._reset()
                raise ServerUnavailableError(f"no reply from {self.endpoint} within {self.timeout_s:.3g} s "
                                             f"(request {request_id}); the server is gone or stalled: hold the "
                                             "arm, the next call reconnects")
            ready = dict(poller.poll(max(1, int(wait_ms))))
            if self._monitor in ready:
                event = recv_monitor_message(self._monitor)["event"]
                if event in _HANDSHAKE_FAILURES:
                    self._reset()
                    raise AuthenticationError(f"{self.endpoint}: {_HANDSHAKE_FAILURES[event]}; check the keys "
                                              "with `python -m racer_real.keys list`")
            if s in ready:
                frames = s.recv_multipart(copy=False)
                try:
                    header = p.decode_reply(frames)
                except p.RequestError as e:
                    self._reset()
                    raise ProtocolError(f"malformed reply from {self.endpoint}: {e}") from None
                if header["id"] != request_id:
                    self.stale_replies_dropped += 1
                    logger.warning("dropped a reply to request %r while waiting for %r", header["id"], request_id)
                    continue
                self._last_contact = time.perf_counter()
                if header["type"] == p.MsgType.ERROR.value:
                    self._raise_error(header)
                return header

    def _raise_error(self, header: dict):
        code, message = str(header.get("code", "?")), str(header.get("message", ""))
        args = (code, message, str(header.get("field", "")), str(header.get("id", "")))
        if code == p.ErrorCode.UNKNOWN_SESSION.value:
            self.server_info = None
            raise SessionLostError(*args)
        raise ServerRejectedError(*args)

    # ---------------------------------------------------------------------------- public calls
    def handshake(self) -> p.ServerInfo:
        """(Re)connect and agree on protocol version, camera size, bounds and action convention."""
        return self._handshake(time.perf_counter() + self.timeout_s)

    def _handshake(self, deadline: float) -> p.ServerInfo:
        rid = uuid.uuid4().hex
        t_send = time.time()
        header = self._request(p.encode_hello(rid, self.name), rid, deadline)
        t_recv = time.time()
        try:
            info = p.server_info_from_header(header)
        except p.RequestError as e:
            self._reset()
            raise ProtocolError(f"malformed handshake from {self.endpoint}: {e}") from None
        if info.action_convention != p.ACTION_CONVENTION:
            self._reset()
            raise ProtocolError(f"server action convention {info.action_convention} differs from this client's "
                                f"{p.ACTION_CONVENTION}: refusing to interpret its waypoints")
        self._clock_offset_s = info.server_time_s - (t_send + t_recv) / 2
        self.server_info = info
        logger.info("handshake with %s: models %s, session %s", self.endpoint, info.model_ids, info.session)
        return info

    def heartbeat(self) -> dict:
        """Ping the server; returns its stats. A restarted server (new id) clears our session."""
        return self._heartbeat(time.perf_counter() + self.timeout_s)

    def _heartbeat(self, deadline: float) -> dict:
        rid = uuid.uuid4().hex
        header = self._request(p.encode_ping(rid), rid, deadline)
        if self.server_info is not None and header.get("server_id") != self.server_info.server_id:
            logger.warning("policy server %s restarted (new server id): handshaking again", self.endpoint)
            self.server_info = None
        stats = header.get("stats")
        return stats if isinstance(stats, dict) else {}

    def call(self, kind: str, fields: dict, frames: tuple = (), timeout_s: float | None = None) -> dict:
        """One extension request (`serving.admin`: uploads, jobs, model switches); returns the reply's
        ``result`` map. Raises like `step`; the caller decides whether resending is safe (uploads are)."""
        rid = uuid.uuid4().hex
        deadline = time.perf_counter() + (self.timeout_s if timeout_s is None else timeout_s)
        header = {"v": p.PROTOCOL_VERSION, "type": kind, "id": rid, **fields}
        reply = self._request([p.pack(header), *frames], rid, deadline)
        result = reply.get("result")
        if not isinstance(result, dict):
            raise ProtocolError(f"malformed {kind!r} reply from {self.endpoint}: no result map")
        return result

    def step(self, observation: Observation, goal: str, prev_instruction: str,
             operator_instruction: str | None = None, episode: p.SimEpisode | None = None) -> p.StepReply:
        """Ask for the next instruction and waypoint. Raises `ServerUnavailableError` after `timeout_s`
        without a reply, `SessionLostError` if the server restarted, `ServerRejectedError` for a refused
        request; in every case nothing is resent: re-observe and call again."""
        t0 = time.perf_counter()
        deadline = t0 + self.timeout_s
        if self.server_info is not None and t0 - self._last_contact > self.heartbeat_interval_s:
            self._heartbeat(deadline)  # cheap: finds a restarted server before the big message goes out
        if self.server_info is None:
            self._handshake(deadline)
        info = self.server_info
        expected = (info.camera_height_px, info.camera_width_px)
        if observation.rgb.shape[:2] != expected or observation.depth_m.shape != expected:
            raise ConfigError(f"the server expects {expected[1]}x{expected[0]} images, the observation has "
                              f"rgb {observation.rgb.shape} and depth {observation.depth_m.shape}")
        rid = uuid.uuid4().hex
        server_deadline = time.time() + self._clock_offset_s + (deadline - time.perf_counter())
        request = p.StepRequest(request_id=rid, session=info.session, deadline_s=server_deadline, goal=goal,
                                prev_instruction=prev_instruction, operator_instruction=operator_instruction,
                                observation=observation, episode=episode)
        header = self._request(p.encode_step(request), rid, deadline)
        try:
            reply = p.step_reply_from_header(header)
        except (p.RequestError, ValueError) as e:
            raise ProtocolError(f"malformed step reply from {self.endpoint}: {e}") from None
        reply.timings_ms["round_trip_ms"] = (time.perf_counter() - t0) * 1e3
        return reply

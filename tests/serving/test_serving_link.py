"""Server and client over real loopback sockets: steps, several clients, heartbeats, deadlines,
stale replies, backend failures."""

import threading
import time

import msgpack
import numpy as np
import pytest
import zmq

from racer_real.serving import PolicyClient, PolicyServer, ServerConfig, ServerUnavailableError, SessionLostError
from racer_real.serving import protocol as p
from racer_real.serving.server import audit_records
from serving_helpers import H, W, RawPeer, fixed_backend, make_observation, step_request


def test_handshake_and_step(server, endpoint, tmp_path):
    with PolicyClient(endpoint, timeout_s=5.0) as client:
        info = client.handshake()
        assert (info.camera_width_px, info.camera_height_px) == (W, H)
        assert info.model_ids["backend"] == "fixed_waypoint"
        assert info.action_convention["quaternion_order"] == "xyzw"
        reply = client.step(make_observation(), "put the apple in the bowl", "")
        np.testing.assert_allclose(reply.waypoint.to_array(), fixed_backend().config.waypoint)
        assert reply.instruction == "hold the fixed waypoint" and not reply.ask_for_help
        assert {"decode_ms", "queue_ms", "backend_ms", "server_ms", "round_trip_ms"} <= set(reply.timings_ms)
        assert reply.timings_ms["server_ms"] <= reply.timings_ms["round_trip_ms"]
        override = client.step(make_observation(), "put the apple in the bowl", reply.instruction,
                               operator_instruction="No, I changed my mind: put the pear in the bowl")
        assert override.instruction.startswith("No, I changed my mind")
        assert override.request_id != reply.request_id
        assert client.heartbeat()["steps_served"] == 2


def test_wrong_camera_size_is_caught_before_sending(server, endpoint):
    with PolicyClient(endpoint, timeout_s=5.0) as client:
        with pytest.raises(ValueError, match=f"{W}x{H}"):
            client.step(make_observation(width=W * 2, height=H * 2), "g", "")
    assert server.stats["steps_served"] == 0


def test_several_clients_at_once(server, endpoint):
    results, errors = [], []

    def robot(i):
        try:
            with PolicyClient(endpoint, timeout_s=10.0, name=f"robot{i}") as client:
                for k in range(15):
                    results.append(client.step(make_observation(seed=i), f"goal {i}", f"step {k}").request_id)
        except Exception as e:  # collected and reported below
            errors.append(e)

    threads = [threading.Thread(target=robot, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert not errors
    assert len(results) == len(set(results)) == 60
    assert server.stats["steps_served"] == 60 and server.stats["handshakes"] == 4


def test_stalled_backend_raises_within_timeout_and_late_steps_are_not_computed(endpoint, tmp_path):
    audit = tmp_path / "audit.jsonl"
    config = ServerConfig(bind=endpoint, audit_log=str(audit))
    with PolicyServer(fixed_backend(compute_delay_s=1.0), config) as server:
        with PolicyClient(endpoint, timeout_s=0.3) as client:
            client.handshake()
            t0 = time.perf_counter()
            with pytest.raises(ServerUnavailableError, match="within 0.3 s"):
                client.step(make_observation(), "g", "")
            assert 0.29 < time.perf_counter() - t0 < 0.8  # slack for a loaded CI machine
            # The handshake is answered at once although the backend is busy; the step then waits
            # in the queue past its deadline and is refused instead of computed.
            with pytest.raises(ServerUnavailableError):
                client.step(make_observation(), "g", "")
        for _ in range(40):
            if server.stats["errors.deadline_expired"]:
                break
            time.sleep(0.1)
        assert server.stats["errors.deadline_expired"] == 1
        assert server.stats["steps_served"] == 1
    assert len(audit_records(audit)) == 1


def test_ping_is_answered_while_the_backend_thinks(endpoint):
    with PolicyServer(fixed_backend(compute_delay_s=1.0), ServerConfig(bind=endpoint)):
        ctx = zmq.Context()
        peer = RawPeer(ctx, endpoint)
        session = peer.handshake()
        peer.send(p.encode_step(step_request(session, "slow-1")))
        time.sleep(0.1)
        t0 = time.perf_counter()
        peer.send(p.encode_ping("ping-1"))
        assert peer.recv()["type"] == "pong"
        assert time.perf_counter() - t0 < 0.5
        assert peer.recv()["type"] == "step_reply"
        peer.close()
        ctx.term()


def test_stale_reply_is_dropped(endpoint):
    """A peer server that first answers with another request id: the client must wait for its own."""
    ctx = zmq.Context()
    router = ctx.socket(zmq.ROUTER)
    router.linger = 0
    router.bind(endpoint)
    info = fixed_backend().handshake_info()

    def peer_server():
        for _ in range(2):
            if not router.poll(5000):
                return
            ident, header, *rest = router.recv_multipart()
            h = msgpack.unpackb(header)
            if h["type"] == "hello":
                router.send_multipart([ident, *p.encode_welcome(h["id"], "peer", "s", time.time(), info)])
            else:
                wp = fixed_backend()._waypoint
                for rid in ("an-old-request", h["id"]):
                    reply = p.StepReply(assessment="", instruction=rid, ask_for_help=False, waypoint=wp, request_id=rid)
                    router.send_multipart([ident, *p.encode_step_reply(reply)])

    t = threading.Thread(target=peer_server)
    t.start()
    client = PolicyClient(endpoint, timeout_s=5.0, context=ctx)
    reply = client.step(make_observation(), "g", "")
    t.join(timeout=10)
    assert reply.instruction == reply.request_id != "an-old-request"
    assert client.stale_replies_dropped == 1
    client.close()
    router.close()
    ctx.term()


def test_server_restart_between_steps_is_found_by_heartbeat(endpoint):
    with PolicyClient(endpoint, timeout_s=5.0, heartbeat_interval_s=0.05) as client:
        with PolicyServer(fixed_backend(), ServerConfig(bind=endpoint)):
            client.step(make_observation(), "g", "")
            first_id = client.server_info.server_id
        with PolicyServer(fixed_backend(), ServerConfig(bind=endpoint)) as second:
            time.sleep(0.1)
            client.step(make_observation(), "g", "")  # heartbeat sees the new server id, handshakes again
            assert client.server_info.server_id == second.server_id != first_id
            assert second.stats["steps_served"] == 1 and second.stats.get("errors.unknown_session", 0) == 0


def test_unknown_session_duplicate_id_and_backend_error(endpoint):
    class FailingOnGoal(type(fixed_backend())):
        def step(self, request):
            if request.goal == "explode":
                raise RuntimeError("model blew up")
            reply = super().step(request)
            if request.goal == "unencodable":
                reply.timings_ms["tokens"] = "many"  # the server cannot send this: internal_error, not a dead worker
            return reply

    with PolicyServer(FailingOnGoal(fixed_backend().config), ServerConfig(bind=endpoint)) as server:
        ctx = zmq.Context()
        peer = RawPeer(ctx, endpoint)
        peer.send(p.encode_step(step_request("no-such-session", "a")))
        assert peer.recv()["code"] == "unknown_session"
        session = peer.handshake()
        peer.send(p.encode_step(step_request(session, "b")))
        assert peer.recv()["type"] == "step_reply"
        peer.send(p.encode_step(step_request(session, "b")))
        assert peer.recv()["code"] == "duplicate_request"
        peer.send(p.encode_step(step_request(session, "c", goal="explode")))
        err = peer.recv()
        assert err["code"] == "backend_error" and "model blew up" in err["message"] and "Traceback" in err["traceback"]
        peer.send(p.encode_step(step_request(session, "c2", goal="unencodable")))
        assert peer.recv()["code"] == "internal_error"
        peer.send(p.encode_step(step_request(session, "d", deadline_in_s=-1.0)))
        assert peer.recv()["code"] == "deadline_expired"
        peer.send(p.encode_step(step_request(session, "e")))
        assert peer.recv()["type"] == "step_reply"
        assert server.stats["steps_served"] == 2  # b and e; c2 was computed but never sent
        peer.close()
        ctx.term()
    with PolicyClient(endpoint, timeout_s=0.5) as client:  # nobody listens now
        with pytest.raises(ServerUnavailableError):
            client.handshake()


def test_client_raises_session_lost_and_recovers(endpoint):
    """A step reaching a server that does not know the session is refused, nothing is computed,
    and the next call handshakes again (the caller sends a new observation)."""
    with PolicyServer(fixed_backend(), ServerConfig(bind=endpoint, max_sessions=1)) as server:
        with PolicyClient(endpoint, timeout_s=5.0) as a, PolicyClient(endpoint, timeout_s=5.0) as b:
            a.handshake()
            b.handshake()  # evicts a's session (max_sessions=1)
            with pytest.raises(SessionLostError):
                a.step(make_observation(), "g", "")
            assert a.step(make_observation(), "g", "").waypoint is not None
            assert server.stats["steps_served"] == 1


def test_busy_when_the_queue_is_full(endpoint):
    with PolicyServer(fixed_backend(compute_delay_s=0.5), ServerConfig(bind=endpoint, max_queue=1)):
        ctx = zmq.Context()
        peer = RawPeer(ctx, endpoint)
        session = peer.handshake()
        for i in range(3):
            peer.send(p.encode_step(step_request(session, f"q{i}")))
            if i == 0:
                time.sleep(0.2)  # the worker takes q0; q1 waits in the queue of 1; q2 finds it full
        replies = [peer.recv() for _ in range(3)]
        kinds = sorted(r.get("code", r["type"]) for r in replies)
        assert kinds == ["busy", "step_reply", "step_reply"]
        peer.close()
        ctx.term()

"""1,000 malformed or random requests over a real socket: each gets a structured error reply and
the server keeps answering a well-behaved client correctly."""

import msgpack
import numpy as np
import zmq

from racer_real.serving import PolicyClient
from racer_real.serving import protocol as p
from serving_helpers import RawPeer, fixed_backend, make_observation, step_request

N_REQUESTS = 1000
# A value of the wrong type for every field (None is a valid operator_instruction, so never drawn for it).
_WRONG = [7, -1.5, True, [1, 2], {"a": 1}, b"\x00\x01", None, "text"]
_VALID_TYPES = {"v": int, "type": str, "id": str, "session": str, "deadline_s": float, "goal": str,
                "prev_instruction": str, "operator_instruction": str}


def _wrong_value(rng, key):
    ok = _VALID_TYPES.get(key)
    pool = [v for v in _WRONG if not (ok is not None and isinstance(v, ok) and not isinstance(v, bool))]
    if key == "operator_instruction":
        pool = [v for v in pool if v is not None]
    if ok is float:
        pool = [v for v in pool if not isinstance(v, int) or isinstance(v, bool)]
    return pool[rng.integers(len(pool))]


def _random_msgpack(rng):
    choices = [lambda: int(rng.integers(-1e9, 1e9)), lambda: float(rng.normal()), lambda: "x" * int(rng.integers(50)),
               lambda: bytes(rng.integers(0, 256, int(rng.integers(20)), dtype=np.uint8)), lambda: None]
    obj = {str(rng.integers(100)): choices[rng.integers(len(choices))]() for _ in range(int(rng.integers(6)))}
    return obj if rng.random() < 0.7 else list(obj.values())


def malformed_request(rng, session, valid_parts, i):
    """One request that must be refused, and the id the error reply must carry ("" if none)."""
    rid = f"fuzz-{i}"
    header = msgpack.unpackb(valid_parts[0])
    header["id"] = rid
    rgb, depth = valid_parts[1], valid_parts[2]
    kind = rng.integers(10)
    if kind == 0:  # random bytes, random number of frames
        return [bytes(rng.integers(0, 256, int(rng.integers(1, 200)), dtype=np.uint8))
                for _ in range(int(rng.integers(1, 4)))], ""
    if kind == 1:  # msgpack, but not a request
        return [p.pack(_random_msgpack(rng))], ""
    if kind == 2:  # a field missing (top level or in obs)
        target = header if rng.random() < 0.5 else header["obs"]
        keys = [k for k in target if k not in ("id", "operator_instruction")]
        del target[keys[rng.integers(len(keys))]]
        return [p.pack(header), rgb, depth], rid
    if kind == 3:  # a field of the wrong type
        keys = [k for k in header if k != "id"]
        key = keys[rng.integers(len(keys))]
        header[key] = _wrong_value(rng, key)
        return [p.pack(header), rgb, depth], rid
    if kind == 4:  # wrong version or unknown type
        if rng.random() < 0.5:
            header["v"] = int(rng.choice([0, 2, 99, -1]))
        else:
            header["type"] = str(rng.choice(["teleport", "STEP", "", "step "]))
        return [p.pack(header), rgb, depth], rid
    if kind == 5:  # wrong dtype or shape declared
        image = str(rng.choice(["rgb", "depth"]))
        if rng.random() < 0.5:
            header["obs"][image]["dtype"] = str(rng.choice(["<f8", ">f4", "|i1", "<u2", "float32"]))
        else:
            header["obs"][image]["shape"] = [int(x) + int(rng.integers(1, 5)) for x in header["obs"][image]["shape"]]
        return [p.pack(header), rgb, depth], rid
    if kind == 6:  # frame bytes do not match the declared shape: truncated or oversized
        cut = int(rng.integers(1, 100))
        frames = [rgb[:-cut], depth] if rng.random() < 0.5 else [rgb, depth + b"\0" * cut * 4]
        return [p.pack(header), *frames], rid
    if kind == 7:  # too few or too many frames
        n = int(rng.integers(0, 3))
        extra = [b"x"] * int(rng.integers(1, 3))
        return [p.pack(header), *([rgb, depth][:n] if n < 2 else [rgb, depth, *extra])], rid
    if kind == 8:  # expired deadline, unknown session
        if rng.random() < 0.5:
            header["deadline_s"] = 1.0
        else:
            header["session"] = "forged-" + str(i)
        return [p.pack(header), rgb, depth], rid
    # kind 9: non-finite or out-of-range numbers
    key = str(rng.choice(["joint_positions", "X_BaseEE", "gripper_width_m", "timestamp_s"]))
    value = header["obs"][key]
    if isinstance(value, list):
        value[int(rng.integers(len(value)))] = float(rng.choice([np.nan, np.inf, -np.inf]))
    else:
        value = float(rng.choice([np.nan, np.inf, -1.0] if key == "gripper_width_m" else [np.nan, -np.inf]))
    header["obs"][key] = value
    return [p.pack(header), rgb, depth], rid


def test_thousand_malformed_requests_leave_the_server_answering(server, endpoint):
    rng = np.random.default_rng(0)
    ctx = zmq.Context()
    peer = RawPeer(ctx, endpoint)
    session = peer.handshake()
    valid = p.encode_step(step_request(session, "template"))
    valid_parts = [valid[0], valid[1].tobytes(), valid[2].tobytes()]
    expected_waypoint = np.asarray(fixed_backend().config.waypoint)
    codes = set()
    with PolicyClient(endpoint, timeout_s=5.0, name="good-robot") as good:
        for i in range(N_REQUESTS):
            parts, rid = malformed_request(rng, session, valid_parts, i)
            peer.send(parts)
            reply = peer.recv(timeout_s=5.0)
            assert reply is not None, f"no reply to malformed request {i}"
            assert reply["type"] == "error", (i, reply)
            assert reply["v"] == p.PROTOCOL_VERSION and reply["message"]
            if rid:
                assert reply["id"] == rid, (i, reply)
            codes.add(reply["code"])
            if i % 50 == 0:
                answer = good.step(make_observation(seed=i), "put the apple in the bowl", "")
                np.testing.assert_allclose(answer.waypoint.to_array(), expected_waypoint)
    assert server.stats["steps_served"] == N_REQUESTS // 50
    assert sum(v for k, v in server.stats.items() if k.startswith("errors.")) == N_REQUESTS
    assert {"bad_header", "missing_field", "bad_field", "unsupported_version", "unknown_type", "bad_dtype",
            "bad_shape", "oversized", "bad_frames", "deadline_expired", "unknown_session"} <= codes
    peer.close()
    ctx.term()


def test_frame_over_maxmsgsize_drops_only_that_connection(server, endpoint):
    """Beyond ZMQ_MAXMSGSIZE libzmq cuts the connection before reading it; others are unaffected."""
    ctx = zmq.Context()
    hostile = RawPeer(ctx, endpoint)
    session = hostile.handshake()
    header = p.encode_step(step_request(session, "huge"))[0]
    hostile.send([header, b"\0" * (4 << 20), b"\0"])
    assert hostile.recv(timeout_s=1.0) is None
    with PolicyClient(endpoint, timeout_s=5.0) as good:
        assert good.step(make_observation(), "g", "").waypoint is not None
    hostile.close()
    ctx.term()

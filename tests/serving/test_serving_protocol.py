"""Wire protocol: round trips and one structured error per kind of bad request."""

import time

import msgpack
import numpy as np
import pytest

from racer_real.contracts import Waypoint
from racer_real.errors import ConfigError
from racer_real.serving import protocol as p
from serving_helpers import H, W, fixed_backend, make_observation

LIMITS = p.Limits(camera_width_px=W, camera_height_px=H)


def step_parts(**header_changes):
    req = p.StepRequest(request_id="r1", session="s1", deadline_s=time.time() + 10, goal="put the apple in the bowl",
                        prev_instruction="move above the apple", operator_instruction=None,
                        observation=make_observation())
    header, rgb, depth = p.encode_step(req)
    h = msgpack.unpackb(header)
    for key, value in header_changes.items():
        target = h
        *path, last = key.split(".")
        for part in path:
            target = target[part]
        if value is KeyError:
            del target[last]
        else:
            target[last] = value
    return [p.pack(h), rgb.tobytes(), depth.tobytes()]


def test_step_round_trip_keeps_every_field():
    obs = make_observation(seed=3)
    req = p.StepRequest(request_id="abc", session="s", deadline_s=123.0, goal="g", prev_instruction="prev",
                        operator_instruction="No, I changed my mind: the pear", observation=obs)
    got = p.decode_request(p.encode_step(req), LIMITS)
    assert isinstance(got, p.StepRequest)
    assert (got.request_id, got.goal, got.prev_instruction, got.operator_instruction) == \
        ("abc", "g", "prev", "No, I changed my mind: the pear")
    np.testing.assert_array_equal(got.observation.rgb, obs.rgb)
    np.testing.assert_array_equal(got.observation.depth_m, obs.depth_m)
    assert got.observation.depth_m.dtype == np.float32
    np.testing.assert_allclose(got.observation.X_BaseCamera, obs.X_BaseCamera)
    assert got.observation.intrinsics == obs.intrinsics
    assert got.observation.calibration_ref == "sim:ground_truth"


def test_step_reply_round_trip():
    wp = Waypoint(position=[0.4, 0.1, 0.2], quat_xyzw=[0, 1, 0, 0], gripper_open=False, ignore_collision=True)
    reply = p.StepReply(assessment="a", instruction="i", ask_for_help=False, waypoint=wp,
                        timings_ms={"backend_ms": 1.5}, request_id="r")
    got = p.step_reply_from_header(p.decode_reply(p.encode_step_reply(reply)))
    assert got.request_id == "r" and got.instruction == "i" and got.timings_ms == {"backend_ms": 1.5}
    np.testing.assert_allclose(got.waypoint.to_array(), wp.to_array())
    help_reply = p.StepReply(assessment="beyond recovery", instruction="", ask_for_help=True, waypoint=None)
    assert p.step_reply_from_header(p.decode_reply(p.encode_step_reply(help_reply))).waypoint is None
    with pytest.raises(ValueError, match="ask_for_help"):
        p.StepReply(assessment="", instruction="", ask_for_help=False, waypoint=None)


@pytest.mark.parametrize("changes, code, field", [
    ({"v": 2}, p.ErrorCode.UNSUPPORTED_VERSION, "v"),
    ({"v": KeyError}, p.ErrorCode.MISSING_FIELD, "v"),
    ({"type": "teleport"}, p.ErrorCode.UNKNOWN_TYPE, "type"),
    ({"goal": KeyError}, p.ErrorCode.MISSING_FIELD, "goal"),
    ({"goal": 7}, p.ErrorCode.BAD_FIELD, "goal"),
    ({"goal": "x" * 5000}, p.ErrorCode.BAD_FIELD, "goal"),
    ({"deadline_s": float("nan")}, p.ErrorCode.BAD_FIELD, "deadline_s"),
    ({"obs.rgb.dtype": "<f4"}, p.ErrorCode.BAD_DTYPE, "obs.rgb.dtype"),
    ({"obs.depth.dtype": "<u2"}, p.ErrorCode.BAD_DTYPE, "obs.depth.dtype"),
    ({"obs.rgb.shape": [H, W, 4]}, p.ErrorCode.BAD_SHAPE, "obs.rgb.shape"),
    ({"obs.depth.shape": [H * 2, W]}, p.ErrorCode.BAD_SHAPE, "obs.depth.shape"),
    ({"obs.joint_positions": [0.0] * 6}, p.ErrorCode.BAD_FIELD, "obs.joint_positions"),
    ({"obs.X_BaseEE": [2.0] * 16}, p.ErrorCode.BAD_FIELD, "obs.X_BaseEE"),
    ({"obs.gripper_open": 1}, p.ErrorCode.BAD_FIELD, "obs.gripper_open"),
    ({"obs.intrinsics.width_px": W + 1}, p.ErrorCode.BAD_SHAPE, "obs.intrinsics.width_px"),
])
def test_bad_step_headers_name_the_field(changes, code, field):
    with pytest.raises(p.RequestError) as e:
        p.decode_request(step_parts(**changes), LIMITS)
    assert e.value.code == code and e.value.field == field
    assert e.value.request_id == ("r1" if field != "id" else "")


def test_bad_frames():
    parts = step_parts()
    cases = [
        ([b"\xc1garbage"], p.ErrorCode.BAD_HEADER),
        ([p.pack([1, 2, 3])], p.ErrorCode.BAD_HEADER),
        ([b"x" * (LIMITS.max_header_bytes + 1)], p.ErrorCode.OVERSIZED),
        (parts[:2], p.ErrorCode.BAD_FRAMES),
        (parts + [b"extra"], p.ErrorCode.BAD_FRAMES),
        ([parts[0], parts[1] + b"\0" * 10, parts[2]], p.ErrorCode.OVERSIZED),
        ([parts[0], parts[1][:-3], parts[2]], p.ErrorCode.BAD_SHAPE),
        ([], p.ErrorCode.BAD_FRAMES),
    ]
    for frames, code in cases:
        with pytest.raises(p.RequestError) as e:
            p.decode_request(frames, LIMITS)
        assert e.value.code == code, (frames[:1], e.value)


def test_handshake_info_is_checked():
    info = fixed_backend().handshake_info()
    assert p.validate_handshake_info(info) is info
    with pytest.raises(ConfigError, match="scene_bounds"):
        p.validate_handshake_info({k: v for k, v in info.items() if k != "scene_bounds"})
    with pytest.raises(ConfigError, match="camera"):
        p.validate_handshake_info({**info, "camera": {"width_px": 1.5}})
    with pytest.raises(ConfigError, match="plain data"):
        p.validate_handshake_info({**info, "config": {"x": object()}})

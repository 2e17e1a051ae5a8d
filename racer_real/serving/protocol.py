"""Wire protocol of the policy server, version 1: message schema, encoding, decoding, validation.

Every message is one ZMQ multipart message. Part 0 is a msgpack map (the *header*) with at
least ``v`` (protocol version, int) and ``type``; request headers carry ``id`` (request id,
a client-chosen string). A ``step`` request adds two raw frames, sent zero-copy: the RGB image
(H, W, 3) uint8 and the depth image (H, W) float32 metres, both C-contiguous, little endian.
docs/serving.md has the full table of fields. Decoding trusts nothing (see `fields`): every
field is checked for presence, type, range and size, and a failure raises `RequestError` naming
the field, which the server turns into a structured ``error`` reply.
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Any

import numpy as np

from racer_real.contracts import WAYPOINT_DIM, CameraIntrinsics, Observation, SceneBounds, Waypoint
from racer_real.errors import ConfigError
from racer_real.serving.fields import (ErrorCode, RequestError, Fields, image_frame, pack, part_bytes,
                                       unpack_header)

PROTOCOL_VERSION = 1
SUPPORTED_VERSIONS = (1,)

# The one action convention of racer_real (contracts.Waypoint); sent in the handshake so a client
# built against another convention refuses to move instead of misreading the numbers.
ACTION_CONVENTION = {
    "name": "waypoint9",
    "frame": "panda_link0",
    "fields": ["x", "y", "z", "qx", "qy", "qz", "qw", "gripper_open", "ignore_collision"],
    "position_unit": "m",
    "quaternion_order": "xyzw",
}
HANDSHAKE_KEYS = ("model_ids", "config", "camera", "scene_bounds", "action_convention")

RGB_DTYPE = "|u1"
DEPTH_DTYPE = "<f4"


class MsgType(str, enum.Enum):
    HELLO = "hello"
    WELCOME = "welcome"
    PING = "ping"
    PONG = "pong"
    STEP = "step"
    STEP_REPLY = "step_reply"
    ERROR = "error"


@dataclasses.dataclass(frozen=True, kw_only=True)
class Limits:
    """What the server accepts; derived from the backend's handshake info."""

    camera_width_px: int
    camera_height_px: int
    max_header_bytes: int = 64 * 1024  # metadata is < 2 KiB; this bounds msgpack parsing
    max_text_chars: int = 2000  # goal and instructions; the paper's rich instructions are < 100 words
    max_id_chars: int = 64

    def __post_init__(self):
        if self.camera_width_px <= 0 or self.camera_height_px <= 0:
            raise ConfigError(f"camera size must be positive, got {self.camera_width_px}x{self.camera_height_px}")

    @property
    def rgb_bytes(self) -> int:
        return self.camera_width_px * self.camera_height_px * 3

    @property
    def depth_bytes(self) -> int:
        return self.camera_width_px * self.camera_height_px * 4


@dataclasses.dataclass(frozen=True, kw_only=True)
class Hello:
    request_id: str
    client_name: str


@dataclasses.dataclass(frozen=True, kw_only=True)
class Ping:
    request_id: str


@dataclasses.dataclass(frozen=True, kw_only=True)
class AdminRequest:
    """A request of an extension's type (uploads, fine-tuning jobs, model switches: `serving.admin`);
    decoded only as far as version, type and id, the extension checks the rest."""

    request_id: str
    kind: str
    header: dict
    frames: list  # the raw parts after the header


@dataclasses.dataclass(frozen=True, kw_only=True)
class SimEpisode:
    """Optional request metadata of an episode in the Drake twin, for backends that rebuild the
    episode themselves (the scripted expert). Real-robot requests leave it out."""

    episode_id: str  # client-chosen, one per episode
    task: str
    seed: int
    variation: int


@dataclasses.dataclass(frozen=True, kw_only=True)
class StepRequest:
    """One policy step, as the backend receives it."""

    request_id: str
    session: str
    deadline_s: float  # server clock (time.time()); the backend is not called after it
    goal: str
    prev_instruction: str
    operator_instruction: str | None  # a human's instruction for this step (RACER+H), overrides the supervisor
    observation: Observation
    episode: SimEpisode | None = None  # only for sim episodes (see SimEpisode)


@dataclasses.dataclass(frozen=True, kw_only=True)
class StepReply:
    """What the backend answers; the server fills `request_id` and adds its timings."""

    assessment: str  # the supervisor's reading of how the previous instruction went
    instruction: str  # the instruction the actor followed for this waypoint
    ask_for_help: bool  # the supervisor judges the scene beyond recovery: stop and call a human
    waypoint: Waypoint | None  # None only with ask_for_help
    timings_ms: dict[str, float] = dataclasses.field(default_factory=dict)
    request_id: str = ""
    # The 9 numbers as received (client side), before `Waypoint` normalises the quaternion, so the
    # robot loop can refuse a non-unit quaternion instead of silently fixing it.
    raw_waypoint: tuple[float, ...] | None = None

    def __post_init__(self):
        if self.waypoint is None and not self.ask_for_help:
            raise ValueError("a step reply without a waypoint must set ask_for_help")


@dataclasses.dataclass(frozen=True, kw_only=True)
class ServerInfo:
    """The handshake's answer, as the client keeps it."""

    protocol_version: int
    server_id: str  # random per server process: a new one means the server restarted
    session: str
    server_time_s: float
    model_ids: dict[str, str]
    config: dict[str, Any]
    camera_width_px: int
    camera_height_px: int
    scene_bounds: SceneBounds
    action_convention: dict[str, Any]


# ------------------------------------------------------------------------------- client -> server

def encode_hello(request_id: str, client_name: str) -> list[bytes]:
    return [pack({"v": PROTOCOL_VERSION, "type": MsgType.HELLO.value, "id": request_id,
                  "versions": list(SUPPORTED_VERSIONS), "client": client_name})]


def encode_ping(request_id: str) -> list[bytes]:
    return [pack({"v": PROTOCOL_VERSION, "type": MsgType.PING.value, "id": request_id})]


def encode_step(request: StepRequest) -> list:
    """Header + the two image frames; the arrays are sent zero-copy, so do not modify them while sending."""
    obs = request.observation
    rgb = np.ascontiguousarray(obs.rgb, dtype=np.uint8)
    depth = np.ascontiguousarray(obs.depth_m, dtype=np.dtype(DEPTH_DTYPE))
    k = obs.intrinsics
    header = {
        "v": PROTOCOL_VERSION, "type": MsgType.STEP.value, "id": request.request_id,
        "session": request.session, "deadline_s": float(request.deadline_s), "goal": request.goal,
        "prev_instruction": request.prev_instruction, "operator_instruction": request.operator_instruction,
        "obs": {
            "rgb": {"dtype": RGB_DTYPE, "shape": list(rgb.shape)},
            "depth": {"dtype": DEPTH_DTYPE, "shape": list(depth.shape)},
            "intrinsics": {"width_px": k.width_px, "height_px": k.height_px, "fx": k.fx, "fy": k.fy,
                           "cx": k.cx, "cy": k.cy, "distortion": [float(d) for d in k.distortion],
                           "depth_scale_m": k.depth_scale_m},
            "X_BaseCamera": np.asarray(obs.X_BaseCamera, float).reshape(-1).tolist(),
            "joint_positions": np.asarray(obs.joint_positions, float).reshape(-1).tolist(),
            "X_BaseEE": np.asarray(obs.X_BaseEE, float).reshape(-1).tolist(),
            "gripper_width_m": float(obs.gripper_width_m), "gripper_open": bool(obs.gripper_open),
            "timestamp_s": float(obs.timestamp_s), "camera_serial": obs.camera_serial,
            "calibration_ref": obs.calibration_ref,
        },
    }
    if request.episode is not None:
        e = request.episode
        header["episode"] = {"id": e.episode_id, "task": e.task, "seed": int(e.seed), "variation": int(e.variation)}
    return [pack(header), rgb, depth]


def decode_request(parts: list, limits: Limits,
                   extra_types: dict[str, int] | None = None) -> Hello | Ping | StepRequest | AdminRequest:
    """Validate one request (the parts after the ROUTER identity); raises `RequestError`.
    `extra_types` (type -> number of parts) are returned as `AdminRequest`s."""
    if not parts:
        raise RequestError(ErrorCode.BAD_FRAMES, "empty message", "header")
    header = unpack_header(part_bytes(parts[0]), limits.max_header_bytes)
    rid = header.get("id")
    request_id = rid[:limits.max_id_chars] if isinstance(rid, str) else ""
    f = Fields(header, request_id=request_id)
    version = f.get("v", (int,))
    if version not in SUPPORTED_VERSIONS:
        raise RequestError(ErrorCode.UNSUPPORTED_VERSION, f"this server speaks protocol versions "
                           f"{list(SUPPORTED_VERSIONS)}, the request is version {version}: update the client "
                           "or the server", "v", request_id)
    kind = f.get("type", (str,))
    request_id = f.text("id", limits.max_id_chars)
    if not request_id:
        raise RequestError(ErrorCode.BAD_FIELD, "request id must not be empty", "id")
    expected_parts = {MsgType.HELLO.value: 1, MsgType.PING.value: 1, MsgType.STEP.value: 3, **(extra_types or {})}
    if kind not in expected_parts:
        raise RequestError(ErrorCode.UNKNOWN_TYPE, f"unknown request type {kind[:32]!r}; requests are "
                           f"{sorted(expected_parts)}", "type", request_id)
    if len(parts) != expected_parts[kind]:
        raise RequestError(ErrorCode.BAD_FRAMES, f"a {kind!r} request has {expected_parts[kind]} parts, "
                           f"got {len(parts)}", "frames", request_id)
    if kind == MsgType.HELLO.value:
        return Hello(request_id=request_id, client_name=f.text("client", limits.max_id_chars, optional=True) or "")
    if kind == MsgType.PING.value:
        return Ping(request_id=request_id)
    if kind != MsgType.STEP.value:
        return AdminRequest(request_id=request_id, kind=kind, header=header, frames=list(parts[1:]))
    return _decode_step(f, parts, limits, request_id)


def _decode_step(f: Fields, parts: list, limits: Limits, request_id: str) -> StepRequest:
    session = f.text("session", limits.max_id_chars)
    deadline_s = f.number("deadline_s")
    goal = f.text("goal", limits.max_text_chars)
    prev = f.text("prev_instruction", limits.max_text_chars)
    operator = f.text("operator_instruction", limits.max_text_chars, optional=True)
    o = f.sub("obs")
    h, w = limits.camera_height_px, limits.camera_width_px
    rgb = image_frame(o.sub("rgb"), parts[1], RGB_DTYPE, (h, w, 3), limits.rgb_bytes, "rgb")
    depth = image_frame(o.sub("depth"), parts[2], DEPTH_DTYPE, (h, w), limits.depth_bytes, "depth")
    k = o.sub("intrinsics")
    if k.get("width_px", (int,)) != w or k.get("height_px", (int,)) != h:
        raise RequestError(ErrorCode.BAD_SHAPE, f"intrinsics must be for the {w}x{h} image",
                           k.prefix + "width_px", request_id)
    intrinsics = CameraIntrinsics(width_px=w, height_px=h, fx=k.number("fx", 1e-6), fy=k.number("fy", 1e-6),
                                  cx=k.number("cx"), cy=k.number("cy"),
                                  distortion=tuple(k.vector("distortion", 5)),
                                  depth_scale_m=k.number("depth_scale_m", 1e-9))
    observation = Observation(
        rgb=rgb, depth_m=depth, intrinsics=intrinsics, X_BaseCamera=o.pose("X_BaseCamera"),
        joint_positions=o.vector("joint_positions", 7), X_BaseEE=o.pose("X_BaseEE"),
        gripper_width_m=o.number("gripper_width_m", 0.0), gripper_open=o.get("gripper_open", (bool,)),
        timestamp_s=o.number("timestamp_s"), camera_serial=o.text("camera_serial", limits.max_id_chars),
        calibration_ref=o.text("calibration_ref", limits.max_text_chars))
    episode = None
    if f.get("episode", (dict,), optional=True) is not None:
        e = f.sub("episode")
        episode = SimEpisode(episode_id=e.text("id", limits.max_id_chars), task=e.text("task", limits.max_id_chars),
                             seed=e.get("seed", (int,)), variation=e.get("variation", (int,)))
    return StepRequest(request_id=request_id, session=session, deadline_s=deadline_s, goal=goal,
                       prev_instruction=prev, operator_instruction=operator, observation=observation,
                       episode=episode)


# ------------------------------------------------------------------------------- server -> client

def encode_welcome(request_id: str, server_id: str, session: str, server_time_s: float, info: dict) -> list[bytes]:
    return [pack({"v": PROTOCOL_VERSION, "type": MsgType.WELCOME.value, "id": request_id,
                  "server_id": server_id, "session": session, "server_time_s": server_time_s, "info": info})]


def encode_pong(request_id: str, server_id: str, server_time_s: float, stats: dict) -> list[bytes]:
    return [pack({"v": PROTOCOL_VERSION, "type": MsgType.PONG.value, "id": request_id, "server_id": server_id,
                  "server_time_s": server_time_s, "stats": stats})]


def encode_step_reply(reply: StepReply) -> list[bytes]:
    waypoint = None if reply.waypoint is None else reply.waypoint.to_array().tolist()
    return [pack({"v": PROTOCOL_VERSION, "type": MsgType.STEP_REPLY.value, "id": reply.request_id,
                  "assessment": reply.assessment, "instruction": reply.instruction,
                  "ask_for_help": bool(reply.ask_for_help), "waypoint": waypoint,
                  "timings_ms": {str(k): float(v) for k, v in reply.timings_ms.items()}})]


def encode_error(code: ErrorCode, message: str, request_id: str = "", field: str = "", **extra) -> list[bytes]:
    """The error reply keeps this layout in every protocol version, so any client can read it."""
    return [pack({"v": PROTOCOL_VERSION, "type": MsgType.ERROR.value, "id": request_id, "code": code.value,
                  "field": field, "message": message, "supported_versions": list(SUPPORTED_VERSIONS), **extra})]


def validate_handshake_info(info: dict) -> dict:
    """Check a backend's `handshake_info()` at server start; raises ConfigError naming the bad key."""
    missing = [k for k in HANDSHAKE_KEYS if k not in info]
    if missing:
        raise ConfigError(f"backend handshake_info() lacks {missing}; it must have {list(HANDSHAKE_KEYS)}")
    camera = info["camera"]
    if not (isinstance(camera, dict) and isinstance(camera.get("width_px"), int)
            and isinstance(camera.get("height_px"), int)):
        raise ConfigError(f"handshake_info()['camera'] must be {{'width_px': int, 'height_px': int}}, got {camera}")
    bounds = info["scene_bounds"]
    SceneBounds(lower=tuple(bounds["lower"]), upper=tuple(bounds["upper"]))
    try:
        pack(info)
    except TypeError as e:
        raise ConfigError(f"handshake_info() must hold plain data (str, numbers, lists, dicts): {e}") from None
    return info


def decode_reply(parts: list) -> dict:
    """Parse a server reply into its header map; a malformed reply raises `RequestError`."""
    if len(parts) != 1:
        raise RequestError(ErrorCode.BAD_FRAMES, f"a reply has 1 part, got {len(parts)}", "frames")
    header = unpack_header(part_bytes(parts[0]), 1 << 20)
    f = Fields(header)
    f.get("type", (str,))
    f.get("id", (str,))
    return header


def step_reply_from_header(header: dict) -> StepReply:
    f = Fields(header, request_id=header.get("id", ""))
    raw = f.get("waypoint", (list,), optional=True)
    raw = None if raw is None else f.vector("waypoint", WAYPOINT_DIM)
    waypoint = None if raw is None else Waypoint.from_array(raw)
    timings = f.get("timings_ms", (dict,))
    return StepReply(request_id=f.get("id", (str,)), assessment=f.get("assessment", (str,)),
                     instruction=f.get("instruction", (str,)), ask_for_help=f.get("ask_for_help", (bool,)),
                     waypoint=waypoint, timings_ms={str(k): float(v) for k, v in timings.items()},
                     raw_waypoint=None if raw is None else tuple(float(v) for v in raw))


def server_info_from_header(header: dict) -> ServerInfo:
    f = Fields(header)
    info = f.sub("info")
    camera = info.sub("camera")
    bounds = info.sub("scene_bounds")
    return ServerInfo(protocol_version=f.get("v", (int,)), server_id=f.get("server_id", (str,)),
                      session=f.get("session", (str,)), server_time_s=f.number("server_time_s"),
                      model_ids=info.get("model_ids", (dict,)), config=info.get("config", (dict,)),
                      camera_width_px=camera.get("width_px", (int,)), camera_height_px=camera.get("height_px", (int,)),
                      scene_bounds=SceneBounds(lower=tuple(bounds.vector("lower", 3).tolist()),
                                               upper=tuple(bounds.vector("upper", 3).tolist())),
                      action_convention=info.get("action_convention", (dict,)))

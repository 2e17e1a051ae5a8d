"""Checked access to untrusted msgpack headers and raw image frames: every failure is a
`RequestError` with an error code, the field's dotted name and the request id."""

from __future__ import annotations

import enum
import math

import msgpack
import numpy as np

_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])
_EYE3 = np.eye(3)


class ErrorCode(str, enum.Enum):
    BAD_FRAMES = "bad_frames"  # wrong number of parts for the message type
    BAD_HEADER = "bad_header"  # part 0 is not a msgpack map, or too large
    UNSUPPORTED_VERSION = "unsupported_version"
    UNKNOWN_TYPE = "unknown_type"
    MISSING_FIELD = "missing_field"
    BAD_FIELD = "bad_field"  # wrong type, non-finite, out of range, too long
    BAD_DTYPE = "bad_dtype"
    BAD_SHAPE = "bad_shape"
    OVERSIZED = "oversized"
    DEADLINE_EXPIRED = "deadline_expired"
    UNKNOWN_SESSION = "unknown_session"  # no handshake on this server (it restarted): handshake again
    DUPLICATE_REQUEST = "duplicate_request"  # a request id seen before: the server never runs a motion twice
    BUSY = "busy"  # the backend queue is full
    BACKEND_ERROR = "backend_error"
    INTERNAL_ERROR = "internal_error"  # a server bug on this request; it keeps serving
    # Remote fine-tuning (serving.admin):
    UNAUTHORIZED = "unauthorized"  # uploads, jobs and model switches need a CURVE key the server names an admin
    BAD_CHECKSUM = "bad_checksum"  # a chunk or a finished upload does not match its sha256: resend it
    BAD_OFFSET = "bad_offset"  # a chunk not at the received length (`expected_offset` says where to go on)
    NOT_FOUND = "not_found"  # no such upload, job or checkpoint
    CONFLICT = "conflict"  # e.g. a job is already running, or no previous model to roll back to


class RequestError(Exception):
    """A request failed validation; the server answers it with an ``error`` reply."""

    def __init__(self, code: ErrorCode, message: str, field: str = "", request_id: str = ""):
        super().__init__(f"{code.value}: {message}")
        self.code = code
        self.message = message
        self.field = field
        self.request_id = request_id


def pack(header: dict) -> bytes:
    return msgpack.packb(header, use_bin_type=True)


def unpack_header(data: bytes, limit: int) -> dict:
    if len(data) > limit:
        raise RequestError(ErrorCode.OVERSIZED, f"header is {len(data)} bytes, the limit is {limit}", "header")
    try:
        header = msgpack.unpackb(data, raw=False, strict_map_key=True, max_str_len=limit,
                                 max_bin_len=limit, max_array_len=4096, max_map_len=256)
    except Exception as e:  # msgpack raises a zoo of types (ExtraData, FormatError, UnicodeDecodeError, ...)
        raise RequestError(ErrorCode.BAD_HEADER, f"part 0 is not valid msgpack ({type(e).__name__})",
                           "header") from None
    if not isinstance(header, dict):
        raise RequestError(ErrorCode.BAD_HEADER, f"part 0 must be a msgpack map, got {type(header).__name__}",
                           "header")
    return header


def part_bytes(part) -> bytes:
    return part.bytes if hasattr(part, "bytes") else bytes(part)


def part_buffer(part) -> memoryview:
    return part.buffer if hasattr(part, "buffer") else memoryview(part)


class Fields:
    """Typed access to a header map; every failure names the field and carries the request id."""

    def __init__(self, data: dict, prefix: str = "", request_id: str = ""):
        self.data, self.prefix, self.request_id = data, prefix, request_id

    def _err(self, code: ErrorCode, key: str, message: str) -> RequestError:
        return RequestError(code, message, self.prefix + key, self.request_id)

    def get(self, key: str, kinds: tuple, optional: bool = False):
        if key not in self.data:
            if optional:
                return None
            raise self._err(ErrorCode.MISSING_FIELD, key, f"field {self.prefix + key!r} is required")
        value = self.data[key]
        if optional and value is None:
            return None
        if isinstance(value, bool) and bool not in kinds:
            raise self._err(ErrorCode.BAD_FIELD, key, f"expected {kinds[0].__name__}, got a bool")
        if not isinstance(value, kinds):
            raise self._err(ErrorCode.BAD_FIELD, key, f"expected {kinds[0].__name__}, got {type(value).__name__}")
        return value

    def text(self, key: str, max_chars: int, optional: bool = False) -> str | None:
        value = self.get(key, (str,), optional)
        if value is not None and len(value) > max_chars:
            raise self._err(ErrorCode.BAD_FIELD, key, f"is {len(value)} characters, the limit is {max_chars}")
        return value

    def number(self, key: str, minimum: float = -math.inf) -> float:
        value = float(self.get(key, (float, int)))
        if not math.isfinite(value) or value < minimum:
            raise self._err(ErrorCode.BAD_FIELD, key, f"must be a finite number >= {minimum}, got {value}")
        return value

    def vector(self, key: str, n: int) -> np.ndarray:
        value = self.get(key, (list,))
        if len(value) != n or not all(isinstance(v, (float, int)) and not isinstance(v, bool) for v in value):
            raise self._err(ErrorCode.BAD_FIELD, key, f"must be a list of {n} numbers")
        a = np.asarray(value, dtype=float)
        if not np.isfinite(a).all():
            raise self._err(ErrorCode.BAD_FIELD, key, "has non-finite values")
        return a

    def pose(self, key: str) -> np.ndarray:
        X = self.vector(key, 16).reshape(4, 4)
        R = X[:3, :3]
        if np.abs(X[3] - _LAST_ROW).max() > 1e-6 or np.abs(R @ R.T - _EYE3).max() > 1e-3:  # not np.allclose: 10x slower
            raise self._err(ErrorCode.BAD_FIELD, key, "must be a row-major 4x4 rigid transform")
        return X

    def sub(self, key: str) -> "Fields":
        return Fields(self.get(key, (dict,)), f"{self.prefix}{key}.", self.request_id)


def image_frame(meta: Fields, part, dtype: str, shape: tuple[int, ...], limit: int, name: str) -> np.ndarray:
    got_dtype = meta.get("dtype", (str,))
    if got_dtype != dtype:
        raise RequestError(ErrorCode.BAD_DTYPE, f"{name} must have dtype {dtype!r}, got {got_dtype[:16]!r}",
                           meta.prefix + "dtype", meta.request_id)
    got_shape = tuple(meta.get("shape", (list,)))
    if got_shape != shape:
        raise RequestError(ErrorCode.BAD_SHAPE, f"{name} must have shape {list(shape)} (the server's camera "
                           f"size), got {list(got_shape)[:4]}", meta.prefix + "shape", meta.request_id)
    buf = part_buffer(part)
    if buf.nbytes > limit:
        raise RequestError(ErrorCode.OVERSIZED, f"{name} frame is {buf.nbytes} bytes, expected {limit}",
                           name, meta.request_id)
    if buf.nbytes != limit:
        raise RequestError(ErrorCode.BAD_SHAPE, f"{name} frame is {buf.nbytes} bytes, shape {list(shape)} "
                           f"needs {limit}", name, meta.request_id)
    return np.frombuffer(buf, dtype=np.dtype(dtype)).reshape(shape)  # zero-copy view of the ZMQ frame

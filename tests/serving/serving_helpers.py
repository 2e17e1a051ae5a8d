"""Helpers for the serving tests: free ports, observations, checkpoints, `serve` as a child process."""

from __future__ import annotations

import socket
import subprocess
import time
from pathlib import Path

import numpy as np
import yaml

from racer_real.contracts import CameraIntrinsics, Observation
from racer_real.serving import FixedWaypointBackend, FixedWaypointConfig, process

REPO = Path(__file__).resolve().parents[2]
# Small camera for most tests: the protocol does not care about the size, CI time does.
W, H = 64, 48


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def make_observation(width: int = W, height: int = H, seed: int = 0) -> Observation:
    rng = np.random.default_rng(seed)
    X_BaseCamera = np.eye(4)
    X_BaseCamera[:3, 3] = [1.2, 0.0, 0.6]
    return Observation(rgb=rng.integers(0, 255, (height, width, 3), dtype=np.uint8),
                       depth_m=rng.uniform(0.3, 2.0, (height, width)).astype(np.float32),
                       intrinsics=CameraIntrinsics.from_fov(width, height, 87.0, 58.0), X_BaseCamera=X_BaseCamera,
                       joint_positions=np.zeros(7), X_BaseEE=np.eye(4), gripper_width_m=0.08, gripper_open=True,
                       timestamp_s=time.time(), camera_serial="sim", calibration_ref="sim:ground_truth")


def fixed_backend(**kw) -> FixedWaypointBackend:
    return FixedWaypointBackend(FixedWaypointConfig(camera_width_px=W, camera_height_px=H, **kw))


def write_checkpoint(folder: Path, **kw) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "backend.yaml").write_text(yaml.safe_dump({"kind": "fixed_waypoint", "camera_width_px": W,
                                                         "camera_height_px": H, **kw}))
    return folder


def spawn_serve(checkpoint: Path, endpoint: str, *extra: str, timeout_s: float = 30.0) -> subprocess.Popen:
    return process.spawn_serve(checkpoint, endpoint, *extra, timeout_s=timeout_s, stderr=subprocess.PIPE, cwd=REPO)


def stop_process(proc: subprocess.Popen) -> None:
    process.stop_serve(proc, timeout_s=10)


class RawPeer:
    """A bare DEALER socket speaking the protocol by hand: sends what a buggy or hostile client would."""

    def __init__(self, context, endpoint: str, keys=None):
        import zmq

        self.socket = context.socket(zmq.DEALER)
        self.socket.linger = 0
        if keys is not None:
            keys.apply(self.socket)
        self.socket.connect(endpoint)

    def send(self, parts: list) -> None:
        self.socket.send_multipart(parts, copy=False)

    def recv(self, timeout_s: float = 5.0) -> dict | None:
        import msgpack

        if not self.socket.poll(int(timeout_s * 1000)):
            return None
        frames = self.socket.recv_multipart()
        assert len(frames) == 1, frames
        return msgpack.unpackb(frames[0])

    def handshake(self) -> str:
        from racer_real.serving import protocol as p

        self.send(p.encode_hello("hello-1", "raw"))
        reply = self.recv()
        assert reply["type"] == "welcome", reply
        return reply["session"]

    def close(self) -> None:
        self.socket.close(linger=0)


def step_request(session: str, request_id: str, deadline_in_s: float = 10.0, **kw):
    from racer_real.serving import protocol as p

    fields = dict(goal="put the apple in the bowl", prev_instruction="", operator_instruction=None,
                  observation=make_observation())
    fields.update(kw)
    return p.StepRequest(request_id=request_id, session=session, deadline_s=time.time() + deadline_in_s, **fields)

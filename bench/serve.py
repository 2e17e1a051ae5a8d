"""Per-step transport round trip of the policy server vs an openpi-style websocket + msgpack-numpy link.

    python bench/serve.py [--steps 300] [--rounds 6] [--json PATH]

One observation of the D455's best depth mode (848x480 RGB uint8 + 848x480 float32 depth, 2.85 MB)
goes to a server that answers a fixed waypoint, and the reply comes back. Every server runs in
its own process on loopback, as it would on its own machine:

- pyzmq floor:    bare DEALER/ROUTER, the same frames zero-copy, a 1-byte answer (nothing to beat);
- racer_real:     `python -m racer_real.serve --insecure` + `PolicyClient.step` (FixedWaypointBackend);
- pyzmq CURVE floor: the bare link encrypted (libsodium's cost of 2.85 MB each step);
- racer_real CURVE: the same with CURVE keys (encrypted and authenticated);
- openpi:         openpi-client's `WebsocketClientPolicy.infer` (msgpack-numpy over websockets)
                  against a minimal websockets server shaped like openpi's WebsocketPolicyServer
                  (metadata on connect, unpack, answer the action with server timings).

The transports are measured in interleaved rounds so background load hits them alike. Targets:
racer_real >= 4x faster than openpi (median) without encryption, and faster with CURVE on.
Exit status 0 only when both hold.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from racer_real.config import atomic_write_text  # noqa: E402
from racer_real.contracts import CameraIntrinsics, Observation  # noqa: E402
from racer_real.serving import ClientKeys, PolicyClient, ServerKeys  # noqa: E402
from racer_real.serving.keys import create_client_keys, create_server_keys  # noqa: E402

WAYPOINT = [0.5, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def make_observation(width: int, height: int, seed: int) -> Observation:
    rng = np.random.default_rng(seed)
    return Observation(rgb=rng.integers(0, 255, (height, width, 3), dtype=np.uint8),
                       depth_m=rng.uniform(0.3, 3.0, (height, width)).astype(np.float32),
                       intrinsics=CameraIntrinsics.from_fov(width, height, 87.0, 58.0), X_BaseCamera=np.eye(4),
                       joint_positions=np.zeros(7), X_BaseEE=np.eye(4), gripper_width_m=0.08, gripper_open=True,
                       timestamp_s=time.time())


# ------------------------------------------------------------------------------------ peer servers

def zmq_floor_server(port: int, secret_key: bytes | None = None, public_key: bytes | None = None) -> None:
    import zmq

    ctx = zmq.Context()
    router = ctx.socket(zmq.ROUTER)
    router.linger = 0
    if secret_key is not None:  # CURVE without a ZAP handler: encryption cost only, no key check
        router.curve_secretkey, router.curve_publickey, router.curve_server = secret_key, public_key, True
    router.bind(f"tcp://127.0.0.1:{port}")
    while True:
        frames = router.recv_multipart(copy=False)
        np.frombuffer(frames[2].buffer, np.uint8)  # touch the payload as a server would
        router.send_multipart([frames[0], b"k"])


def openpi_style_server(port: int) -> None:
    """openpi's WebsocketPolicyServer, minus the policy: metadata on connect, then unpack -> answer."""
    import asyncio

    import websockets.asyncio.server
    from openpi_client import msgpack_numpy

    packer = msgpack_numpy.Packer()
    action = np.asarray(WAYPOINT)

    async def handler(ws):
        await ws.send(packer.pack({"model": "fixed_waypoint"}))
        async for message in ws:
            t0 = time.monotonic()
            obs = msgpack_numpy.unpackb(message)
            infer_ms = (time.monotonic() - t0) * 1e3
            await ws.send(packer.pack({"actions": action, "n": len(obs), "server_timing": {"infer_ms": infer_ms}}))

    async def main():
        async with websockets.asyncio.server.serve(handler, "127.0.0.1", port, compression=None, max_size=None):
            await asyncio.Future()

    asyncio.run(main())


def wait_port(port: int, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            return
        except OSError:
            time.sleep(0.1)
    raise RuntimeError(f"nothing listens on port {port} after {timeout_s} s")


def spawn_serve(checkpoint: Path, port: int, *extra: str) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "racer_real.serve", "--checkpoint", str(checkpoint),
                             "--bind", f"tcp://127.0.0.1:{port}", *extra], cwd=REPO, stdout=subprocess.PIPE,
                            text=True)
    line = proc.stdout.readline()
    if not line.startswith("ready"):
        proc.kill()
        raise RuntimeError(f"serve did not start: {line!r}")
    return proc


# ------------------------------------------------------------------------------------ clients

class ZmqFloor:
    def __init__(self, port: int, obs: Observation, keys: ClientKeys | None = None):
        import zmq

        self.ctx = zmq.Context()
        self.s = self.ctx.socket(zmq.DEALER)
        self.s.linger = 0
        if keys is not None:
            keys.apply(self.s)
        self.s.connect(f"tcp://127.0.0.1:{port}")
        self.frames = [b"{}", np.ascontiguousarray(obs.rgb), np.ascontiguousarray(obs.depth_m)]

    def step(self):
        self.s.send_multipart(self.frames, copy=False)
        if not self.s.poll(5000):
            raise RuntimeError("floor server did not answer")
        self.s.recv_multipart()

    def close(self):
        self.s.close()
        self.ctx.term()


class Ours:
    def __init__(self, port: int, obs: Observation, keys: ClientKeys | None):
        self.client = PolicyClient(f"tcp://127.0.0.1:{port}", keys, timeout_s=5.0)
        self.client.handshake()
        self.obs = obs

    def step(self):
        reply = self.client.step(self.obs, "put the apple in the bowl", "move above the apple")
        assert reply.waypoint is not None

    def close(self):
        self.client.close()


class Openpi:
    def __init__(self, port: int, obs: Observation):
        from openpi_client.websocket_client_policy import WebsocketClientPolicy

        self.policy = WebsocketClientPolicy(host="127.0.0.1", port=port)
        self.obs = {"observation/image": obs.rgb, "observation/depth": obs.depth_m,
                    "observation/state": np.asarray(obs.joint_positions), "prompt": "put the apple in the bowl"}

    def step(self):
        out = self.policy.infer(self.obs)
        assert out["actions"].shape == (9,)

    def close(self):
        self.policy._ws.close()


# ------------------------------------------------------------------------------------ main

def summarize(times_s: list[float]) -> dict:
    a = np.asarray(times_s) * 1e3
    return {"median_ms": float(np.median(a)), "p90_ms": float(np.percentile(a, 90)),
            "p99_ms": float(np.percentile(a, 99)), "n": int(a.size)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=300, help="measured round trips per transport")
    parser.add_argument("--rounds", type=int, default=6, help="interleaved rounds the steps are split into")
    parser.add_argument("--warmup", type=int, default=20)
    parser.add_argument("--width", type=int, default=848)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", metavar="PATH")
    args = parser.parse_args(argv)

    obs = make_observation(args.width, args.height, args.seed)
    payload_mb = (obs.rgb.nbytes + obs.depth_m.nbytes) / 1e6
    work = Path(tempfile.mkdtemp(prefix="racer_bench_serve_"))
    ckpt = work / "ckpt"
    ckpt.mkdir()
    (ckpt / "backend.yaml").write_text(json.dumps({"kind": "fixed_waypoint", "waypoint": WAYPOINT,
                                                   "camera_width_px": args.width, "camera_height_px": args.height}))
    keys_dir = work / "keys"
    create_server_keys(keys_dir)
    client_keys = ClientKeys.load(create_client_keys(keys_dir, "bench"), keys_dir / "server.key")

    ctx = mp.get_context("spawn")
    ports = {name: free_port() for name in ("floor", "curve_floor", "ours", "curve", "openpi")}
    server_keys = ServerKeys.load(keys_dir)
    procs = [ctx.Process(target=zmq_floor_server, args=(ports["floor"],), daemon=True),
             ctx.Process(target=zmq_floor_server, args=(ports["curve_floor"], server_keys.secret, server_keys.public),
                         daemon=True),
             ctx.Process(target=openpi_style_server, args=(ports["openpi"],), daemon=True)]
    for p in procs:
        p.start()
    serves = [spawn_serve(ckpt, ports["ours"], "--insecure"), spawn_serve(ckpt, ports["curve"], "--keys", str(keys_dir))]
    wait_port(ports["floor"])
    wait_port(ports["curve_floor"])
    wait_port(ports["openpi"])
    clients = {}
    try:
        clients = {"pyzmq floor (bare DEALER/ROUTER)": ZmqFloor(ports["floor"], obs),
                   "racer_real plaintext": Ours(ports["ours"], obs, None),
                   "pyzmq CURVE floor (bare, encrypted)": ZmqFloor(ports["curve_floor"], obs, client_keys),
                   "racer_real CURVE": Ours(ports["curve"], obs, client_keys),
                   "openpi websocket+msgpack-numpy": Openpi(ports["openpi"], obs)}
        times = {name: [] for name in clients}
        for client in clients.values():
            for _ in range(args.warmup):
                client.step()
        per_round = max(1, args.steps // args.rounds)
        for _ in range(args.rounds):
            for name, client in clients.items():
                for _ in range(per_round):
                    t0 = time.perf_counter()
                    client.step()
                    times[name].append(time.perf_counter() - t0)
    finally:
        for client in clients.values():
            client.close()
        for proc in serves:
            proc.terminate()
            proc.wait(timeout=10)
        for p in procs:
            p.kill()

    stats = {name: summarize(t) for name, t in times.items()}
    openpi = stats["openpi websocket+msgpack-numpy"]["median_ms"]
    machine = f"{platform.platform()}, {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs"
    print(f"policy transport round trip, {args.width}x{args.height} RGB uint8 + float32 depth "
          f"({payload_mb:.2f} MB), loopback, {machine}, python {platform.python_version()}")
    print(f"{'transport':36s} {'median ms':>10s} {'p90 ms':>8s} {'p99 ms':>8s} {'openpi/this':>12s}")
    for name, s in stats.items():
        print(f"{name:36s} {s['median_ms']:10.2f} {s['p90_ms']:8.2f} {s['p99_ms']:8.2f} "
              f"{openpi / s['median_ms']:11.1f}x")
    speedup_plain = openpi / stats["racer_real plaintext"]["median_ms"]
    speedup_curve = openpi / stats["racer_real CURVE"]["median_ms"]
    ok = speedup_plain >= 4.0 and speedup_curve > 1.0
    print(f"targets: plaintext >= 4x openpi: {speedup_plain:.1f}x {'met' if speedup_plain >= 4 else 'MISSED'}; "
          f"CURVE faster than openpi: {speedup_curve:.1f}x {'met' if speedup_curve > 1 else 'MISSED'}")
    if args.json:
        atomic_write_text(args.json, json.dumps({"machine": machine, "payload_mb": payload_mb, "stats": stats,
                                                 "speedup_plaintext": speedup_plain, "speedup_curve": speedup_curve,
                                                 "targets_met": ok}, indent=2))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

"""Bench: the hardware adapters against franky-sim and librealsense, with their raw peers.

Arm (franky-sim, MuJoCo, loopback): command-to-motion-start latency (call -> first measured
joint change > 1 mrad) of a raw franky `CartesianMotion`, plus what `FrankyArm.execute` adds
before it (limit checks + IK), and waypoint tracking error of both; tracking error both from FK of the measured
joints and from the `O_T_EE` franky-sim reports (its desired pose: why the adapter uses FK).
Camera: inject -> CameraFrame latency at 848x480 through a software device, registered
(pass-through), with `rs.align` (depth imager 59 mm off), a raw syncer read as the floor, and
per-frame playback of a `.db3` recording.

    python bench/hardware.py [--waypoints 10] [--frames 30] [--json out.json]

Uses RACER_FRANKY_SIM if set, else starts franky-sim itself (and stops it by its PID).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from racer_real.contracts import CameraIntrinsics, Waypoint
from racer_real.hardware import kinematics as kin
from racer_real.hardware.franky_arm import FrankyArm, FrankyArmConfig
from racer_real.hardware.host_checks import FCI_PORT, tcp_probe
from racer_real.hardware.motion_limits import check_waypoint
from racer_real.hardware.realsense_camera import RealSenseCamera
from racer_real.hardware.realsense_sources import RecordingEndedError, SoftwareSource
from racer_real.hardware.recording import SoftwareRGBD, write_recording

W, H = 848, 480


def stats(values) -> str:
    v = np.asarray(values, dtype=float)
    return f"{np.median(v):9.2f} {np.percentile(v, 90):9.2f} {np.percentile(v, 99):9.2f}"


def _start_motion_latency(robot, q0, start_fn, timeout_s=5.0) -> float:
    t0 = time.perf_counter()
    start_fn()
    while time.perf_counter() - t0 < timeout_s:
        if np.max(np.abs(np.array(robot.current_joint_positions) - q0)) > 1e-3:
            return (time.perf_counter() - t0) * 1000
        time.sleep(0.0005)
    raise RuntimeError("the arm did not start moving")


def bench_arm(host: str, n: int, rng) -> dict:
    import franky

    out = {k: [] for k in ("adapter_overhead_ms", "raw_latency_ms", "adapter_err_mm", "adapter_err_deg", "adapter_duration_s",
                           "raw_fk_err_mm", "raw_reported_err_mm", "adapter_latency_ms")}
    with FrankyArm(FrankyArmConfig(robot_ip=host, ignore_realtime=True, relative_dynamics_factor=0.3)) as arm:
        robot = arm.robot
        arm.move_to_joints(kin.PANDA_Q_HOME)
        X_home = arm.get_state().X_BaseEE
        for i in range(n):
            X = X_home.copy()
            X[:3, 3] += rng.uniform([-0.1, -0.15, -0.15], [0.1, 0.15, 0.05])
            wp = Waypoint.from_pose(X, gripper_open=True, ignore_collision=True)
            # What FrankyArm.execute does before it commands motion: state read, limit checks, IK.
            # (Polling the joints from a second thread while execute() blocks deadlocks franky's
            # state lock against the GIL, so this part is timed on its own and added to the move latency.)
            t0 = time.perf_counter()
            start = arm.get_state()
            check_waypoint(wp, start.X_BaseEE, arm.config.limits)
            kin.inverse_kinematics(wp.pose(), start.joint_positions)
            out["adapter_overhead_ms"].append((time.perf_counter() - t0) * 1000)
            r = arm.execute(wp)
            out["adapter_err_mm"].append(r.position_error_m * 1000)
            out["adapter_err_deg"].append(r.rotation_error_deg)
            out["adapter_duration_s"].append(r.duration_s)
            arm.move_to_joints(kin.PANDA_Q_HOME)
            # The peer: the same target as a raw franky motion, judged right after join_motion.
            q0 = np.array(robot.current_joint_positions)
            out["raw_latency_ms"].append(_start_motion_latency(
                robot, q0, lambda: robot.move(franky.CartesianMotion(franky.Affine(X)), asynchronous=True)))
            robot.join_motion()
            out["adapter_latency_ms"].append(out["adapter_overhead_ms"][-1] + out["raw_latency_ms"][-1])
            X_fk = kin.forward_kinematics(np.array(robot.current_joint_positions))
            out["raw_fk_err_mm"].append(np.linalg.norm(X_fk[:3, 3] - X[:3, 3]) * 1000)
            out["raw_reported_err_mm"].append(np.linalg.norm(np.array(robot.state.O_T_EE.matrix)[:3, 3] - X[:3, 3]) * 1000)
            arm.move_to_joints(kin.PANDA_Q_HOME)
    return out


def bench_camera(n: int) -> dict:
    color = CameraIntrinsics(width_px=W, height_px=H, fx=431.0, fy=430.5, cx=421.3, cy=242.1)
    depth_k = CameraIntrinsics(width_px=W, height_px=H, fx=425.2, fy=425.2, cx=426.0, cy=238.4)
    X = np.eye(4)
    X[0, 3] = 0.059
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 1.5, (H, W)).astype(np.float32)
    out = {}
    for name, kw in (("registered", dict(depth_intrinsics=color, color_intrinsics=color)),
                     ("aligned", dict(depth_intrinsics=depth_k, color_intrinsics=color, X_ColorDepth=X))):
        device = SoftwareRGBD(**kw)
        times = []
        with RealSenseCamera.from_software(device) as cam:
            for _ in range(n):
                t0 = time.perf_counter()
                device.inject(rgb, depth)
                cam.capture()
                times.append((time.perf_counter() - t0) * 1000)
        out[f"camera_{name}_ms"] = times
    source = SoftwareSource(SoftwareRGBD(depth_intrinsics=color, color_intrinsics=color))
    source.start()  # primes the syncer
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        source.device.inject(rgb, depth)
        fs = source.wait(2.0)
        np.asanyarray(fs.get_depth_frame().get_data())
        np.asanyarray(fs.get_color_frame().get_data())
        times.append((time.perf_counter() - t0) * 1000)
    source.stop()
    out["camera_raw_syncer_ms"] = times
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.db3"
        write_recording(path, [(rgb, depth)] * n, depth_intrinsics=depth_k, color_intrinsics=color, X_ColorDepth=X)
        times = []
        with RealSenseCamera.from_file(path) as cam:
            while True:
                t0 = time.perf_counter()
                try:
                    cam.capture()
                except RecordingEndedError:
                    break
                times.append((time.perf_counter() - t0) * 1000)
        out["camera_playback_aligned_ms"] = times
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--waypoints", type=int, default=10)
    parser.add_argument("--frames", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", metavar="PATH")
    args = parser.parse_args(argv)
    host = os.environ.get("RACER_FRANKY_SIM", "127.0.0.1")
    sim = None
    if tcp_probe(host, FCI_PORT, 1.0) != "open":
        sim = subprocess.Popen(["franky-sim", "--simulator", "mujoco", "--hostname", "127.0.0.1"],
                               env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")},
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        for _ in range(120):
            if tcp_probe(host, FCI_PORT, 0.5) == "open":
                break
            time.sleep(0.5)
        time.sleep(0.5)  # let it accept the probe's close before the real client
    try:
        results = bench_arm(host, args.waypoints, np.random.default_rng(args.seed))
    finally:
        if sim is not None:
            sim.terminate()
            sim.wait(timeout=10)
    results.update(bench_camera(args.frames))
    print(f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs; "
          f"arm: franky-sim (MuJoCo) on loopback, {args.waypoints} waypoints; camera: {args.frames} frames {W}x{H}")
    print(f"{'measure':<44} {'median':>9} {'p90':>9} {'p99':>9}")
    labels = {
        "adapter_overhead_ms": "arm: FrankyArm checks + IK before move (ms)",
        "adapter_latency_ms": "arm: FrankyArm command -> motion start (ms)",
        "raw_latency_ms": "arm: raw franky move -> motion start (ms)",
        "adapter_err_mm": "arm: FrankyArm final error, FK (mm)",
        "adapter_err_deg": "arm: FrankyArm final error (deg)",
        "adapter_duration_s": "arm: FrankyArm execute duration (s)",
        "raw_fk_err_mm": "arm: raw franky at join, FK (mm)",
        "raw_reported_err_mm": "arm: raw franky at join, reported O_T_EE (mm)",
        "camera_registered_ms": "camera: inject -> CameraFrame, registered (ms)",
        "camera_aligned_ms": "camera: inject -> CameraFrame, rs.align (ms)",
        "camera_raw_syncer_ms": "camera: raw syncer, no convert (ms)",
        "camera_playback_aligned_ms": "camera: .db3 playback -> CameraFrame (ms)",
    }
    for key, label in labels.items():
        print(f"{label:<44} {stats(results[key])}")
    if args.json:
        Path(args.json).write_text(json.dumps({k: [float(x) for x in v] for k, v in results.items()}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

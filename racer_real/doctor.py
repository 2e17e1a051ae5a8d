"""`python -m racer_real.doctor`: is this machine ready to run the toolkit beside the real arm?

Checks the arm (network reachability, FCI port, real-time kernel, franky), the RealSense cameras
(serials, firmware against the recommended one, USB 3 link), the calibration file of the camera,
and the GPU; prints what is missing and how to fix it. Exit status 0 only when nothing failed.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import shutil
import subprocess
import sys
from pathlib import Path

from racer_real.config import atomic_write_text
from racer_real.hardware.host_checks import FCI_PORT, GRIPPER_PORT, has_realtime_kernel, tcp_probe

logger = logging.getLogger(__name__)

OK, WARN, FAIL, SKIP = "ok", "warn", "FAIL", "skip"


@dataclasses.dataclass(frozen=True, kw_only=True)
class Check:
    name: str
    status: str  # ok / warn / FAIL / skip
    detail: str
    fix: str = ""


def check_arm(robot_ip: str | None, timeout_s: float = 2.0) -> list[Check]:
    if not robot_ip:
        return [Check(name="arm", status=SKIP, detail="no --robot-ip given", fix="pass --robot-ip to check the arm")]
    out = []
    if shutil.which("ping"):
        ping = subprocess.run(["ping", "-c", "1", "-W", str(max(int(timeout_s), 1)), robot_ip],
                              capture_output=True, text=True)
        out.append(Check(name="arm ping", status=OK if ping.returncode == 0 else WARN,
                         detail=f"{robot_ip} {'answers' if ping.returncode == 0 else 'does not answer'} ping",
                         fix="" if ping.returncode == 0 else "check the cable and that this PC is on the robot's subnet"))
    for port, what in ((FCI_PORT, "FCI"), (GRIPPER_PORT, "gripper")):
        state = tcp_probe(robot_ip, port, timeout_s)
        fixes = {"refused": f"activate FCI in Desk (https://{robot_ip}/desk) after unlocking the joints",
                 "unreachable": f"no answer from {robot_ip}: check the Ethernet cable and the IP address"}
        out.append(Check(name=f"arm {what} port {port}", status=OK if state == "open" else FAIL,
                         detail=f"{robot_ip}:{port} is {state}", fix=fixes.get(state, "")))
    rt = has_realtime_kernel()
    out.append(Check(name="real-time kernel", status=OK if rt else WARN,
                     detail="PREEMPT_RT kernel" if rt else "this kernel is not PREEMPT_RT",
                     fix="" if rt else "install a PREEMPT_RT kernel for the real arm (Franka's FCI docs); "
                                       "franky-sim runs with --ignore-realtime"))
    try:
        import franky  # noqa: F401

        out.append(Check(name="franky-control", status=OK, detail="importable"))
    except ImportError as e:
        out.append(Check(name="franky-control", status=FAIL, detail=str(e), fix="pip install 'racer_real[real]'"))
    return out


def check_cameras(serial: str | None, context=None) -> list[Check]:
    try:
        import pyrealsense2 as rs
    except ImportError as e:
        return [Check(name="pyrealsense2", status=FAIL, detail=str(e),
                      fix="pip install 'racer_real[real]' and apt-get install libusb-1.0-0")]
    context = context if context is not None else rs.context()
    out, serials = [], []

    def info(device, key):
        return device.get_info(key) if device.supports(key) else ""

    for device in context.query_devices():
        s = info(device, rs.camera_info.serial_number)
        serials.append(s)
        name = info(device, rs.camera_info.name)
        fw, fw_rec = info(device, rs.camera_info.firmware_version), info(device, rs.camera_info.recommended_firmware_version)
        usb = info(device, rs.camera_info.usb_type_descriptor)
        out.append(Check(name=f"camera {s}", status=OK, detail=f"{name}, firmware {fw or '?'}, USB {usb or '?'}"))
        if fw and fw_rec and _version(fw) < _version(fw_rec):
            out.append(Check(name=f"camera {s} firmware", status=WARN, detail=f"{fw} is older than {fw_rec}",
                             fix="update it with realsense-viewer or rs-fw-update"))
        if usb and not usb.startswith("3"):
            out.append(Check(name=f"camera {s} USB", status=FAIL, detail=f"linked at USB {usb}",
                             fix="use a USB 3 port (blue) and cable: USB 2 cannot stream depth 848x480 + colour"))
    if not serials:
        out.append(Check(name="camera", status=FAIL if serial else WARN, detail="no RealSense camera connected",
                         fix="plug the D455 into a USB 3 port; check `rs-enumerate-devices`; or use --camera-file"))
    elif serial and serial not in serials:
        out.append(Check(name=f"camera {serial}", status=FAIL, detail=f"not connected (connected: {', '.join(serials)})",
                         fix="pass one of the connected serials with --camera-serial"))
    return out


def _version(text: str) -> tuple[int, ...]:
    return tuple(int(p) for p in text.split(".") if p.isdigit())


def check_calibration(serial: str | None, path: str | None, folder: str = "calibration") -> list[Check]:
    if path is None and serial is None:
        return [Check(name="calibration", status=SKIP, detail="no --camera-serial or --calibration given")]
    from racer_real.calibration.store import calibration_path, load_calibration
    from racer_real.errors import CalibrationError

    file = Path(path) if path else calibration_path(serial, folder)
    try:
        record = load_calibration(file, expected_serial=serial)
    except CalibrationError as e:
        return [Check(name="calibration", status=FAIL, detail=str(e),
                      fix=f"python -m racer_real.calibrate --camera-serial {serial or 'SERIAL'}")]
    status = WARN if record.warnings else OK
    return [Check(name="calibration", status=status, detail=f"{file}: {record.mode}, {record.num_poses} poses, "
                  f"{record.date:%Y-%m-%d}" + ("; " + "; ".join(record.warnings) if record.warnings else ""),
                  fix="re-run python -m racer_real.calibrate" if record.warnings else "")]


def check_gpu() -> list[Check]:
    try:
        import torch
    except ImportError as e:
        return [Check(name="gpu", status=FAIL, detail=f"torch missing: {e}", fix="bash tools/install.sh")]
    if torch.cuda.is_available():
        props = torch.cuda.get_device_properties(0)
        return [Check(name="gpu", status=OK, detail=f"{props.name}, {props.total_memory / 2**30:.0f} GiB, torch {torch.__version__}")]
    return [Check(name="gpu", status=WARN, detail=f"no CUDA device (torch {torch.__version__})",
                  fix="the tiny CPU models run here; the paper-size supervisor needs a CUDA GPU and a CUDA build of torch "
                      "on the serving machine")]


def run_checks(args: argparse.Namespace, camera_context=None) -> list[Check]:
    return (check_arm(args.robot_ip, args.timeout) + check_cameras(args.camera_serial, camera_context)
            + check_calibration(args.camera_serial, args.calibration, args.calibration_dir) + check_gpu())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m racer_real.doctor", description=__doc__.split("\n\n")[0],
                                     epilog="Works without hardware too: it then reports what is missing.")
    parser.add_argument("--robot-ip", help="FCI address of the Panda to check")
    parser.add_argument("--camera-serial", help="serial of the RealSense camera that should be present")
    parser.add_argument("--calibration", help="calibration file to check (default calibration/<serial>.yaml)")
    parser.add_argument("--calibration-dir", default="calibration", help="folder of calibration/<serial>.yaml")
    parser.add_argument("--timeout", type=float, default=2.0, help="seconds to wait for the arm to answer")
    parser.add_argument("--seed", type=int, default=0, help="unused (every command takes it)")
    parser.add_argument("--json", metavar="PATH", help="write the checks as JSON")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    checks = run_checks(args)
    width = max(len(c.name) for c in checks)
    for c in checks:
        print(f"[{c.status:>4}] {c.name:<{width}}  {c.detail}" + (f"\n       {'':<{width}}  fix: {c.fix}" if c.fix else ""))
    failed = [c for c in checks if c.status == FAIL]
    print(f"\n{len(failed)} failed, {sum(c.status == WARN for c in checks)} warnings, "
          f"{sum(c.status == OK for c in checks)} ok")
    if args.json:
        atomic_write_text(Path(args.json), json.dumps({"ok": not failed, "checks": [dataclasses.asdict(c) for c in checks]},
                                                      indent=2))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

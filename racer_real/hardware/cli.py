"""The hardware flags every command shares, and the devices they open.

    add_hardware_arguments(parser)            # --robot-ip --ignore-realtime --camera-serial --camera-file ...
    arm = open_arm(args)                      # FrankyArm, or None without --robot-ip
    camera = open_camera(args)                # RealSenseCamera (live or --camera-file), or None
"""

from __future__ import annotations

import argparse

from racer_real.errors import ConfigError


def add_hardware_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("real hardware")
    g.add_argument("--robot-ip", help="FCI address of the Panda (127.0.0.1 for franky-sim)")
    g.add_argument("--ignore-realtime", action="store_true",
                   help="run libfranka without a PREEMPT_RT kernel (franky-sim, testing)")
    g.add_argument("--dynamics", type=float, default=0.1, help="relative dynamics factor in (0, 1] (default 0.1)")
    g.add_argument("--camera-serial", help="serial of the RealSense camera (default: the only one connected)")
    g.add_argument("--camera-file", metavar="REC", help="play a RealSense recording (.bag or .db3) instead of a camera")


def open_arm(args: argparse.Namespace):
    if not args.robot_ip:
        return None
    from racer_real.hardware.franky_arm import FrankyArm, FrankyArmConfig

    return FrankyArm(FrankyArmConfig(robot_ip=args.robot_ip, ignore_realtime=args.ignore_realtime,
                                     relative_dynamics_factor=args.dynamics))


def open_camera(args: argparse.Namespace):
    from racer_real.hardware.realsense_camera import RealSenseCamera

    if args.camera_file and args.camera_serial:
        raise ConfigError("pass --camera-file or --camera-serial, not both")
    if args.camera_file:
        return RealSenseCamera.from_file(args.camera_file)
    if args.camera_serial:
        return RealSenseCamera.from_serial(args.camera_serial)
    return None

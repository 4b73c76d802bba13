"""Flags that repeat the lab file take their defaults from `--lab LAB --robot ID`.

A device or geometry flag left unset is filled, in this order, from: the robot's entry in the lab
file (when both `--lab` and `--robot` are given), the environment (`M3LAB_PORT_<DEVICE>` for a
port), the built-in default. A flag given on the command line always wins. Only the flags a
parser has are filled (`args` without `--urg` gets no `urg`).
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable
from typing import Any

from m3lab.labconfig import LabConfig, RobotConfig, load_lab_config

#: flag (its argparse dest) -> the robot's value in the lab file, or None where it has none
FROM_ROBOT: dict[str, Callable[[LabConfig, RobotConfig], Any]] = {
    "create": lambda lab, r: r.devices.create.url if r.devices.create else None,
    "urg": lambda lab, r: r.devices.urg.url if r.devices.urg else None,
    "arm": lambda lab, r: r.devices.arm.url if r.devices.arm else None,
    "kinect": lambda lab, r: r.devices.kinect.url if r.devices.kinect else None,
    "model": lambda lab, r: r.devices.create.model if r.devices.create else None,
    "arm_config": lambda lab, r: str(r.arm_config) if r.arm_config else None,
    "laser_mount": lambda lab, r: pose_text(r.laser_mount) if r.laser_mount else None,
    "kinect_mount": lambda lab, r: (f"{r.kinect_mount.x_m:g},{r.kinect_mount.y_m:g},{r.kinect_mount.z_m:g},"
                                    f"{math.degrees(r.kinect_mount.pitch_rad):g}") if r.kinect_mount else None,
    "cache_approach": lambda lab, r: pose_text(lab.caches[0].approach) if lab.caches else None,
}

#: a port flag's environment variable
FROM_ENV = {"create": "M3LAB_PORT_CREATE", "urg": "M3LAB_PORT_URG", "arm": "M3LAB_PORT_ARM",
            "kinect": "M3LAB_PORT_KINECT"}


def pose_text(pose: tuple[float, float, float]) -> str:
    return ",".join(f"{v:g}" for v in pose)


def lab_robot(args: argparse.Namespace) -> tuple[LabConfig, RobotConfig] | None:
    """The lab file and the robot that `--lab` and `--robot` name (both given), else None."""
    if not getattr(args, "lab", None) or not getattr(args, "robot", None):
        return None
    lab = load_lab_config(args.lab)
    return lab, lab.robot(args.robot)


def fill_from_lab(args: argparse.Namespace, builtin: dict[str, Any] | None = None,
                  environ: dict[str, str] | None = None) -> None:
    """Set every flag of FROM_ROBOT that `args` has and the command line left None."""
    environ = os.environ if environ is None else environ
    builtin = builtin or {}
    found = lab_robot(args)
    for dest, from_robot in FROM_ROBOT.items():
        if not hasattr(args, dest) or getattr(args, dest) is not None:
            continue
        value = from_robot(*found) if found else None
        if value is None and dest in FROM_ENV:
            value = environ.get(FROM_ENV[dest]) or None
        if value is None:
            value = builtin.get(dest)
        setattr(args, dest, value)

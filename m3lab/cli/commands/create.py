"""`m3lab create sensors|drive`: diagnostics of an iRobot Create, in the OI's own units (mm, mm/s, deg, mV, mA).

Every subcommand takes `--port URL` (default: $M3LAB_PORT_CREATE). A port that does not answer,
a wrong device or a checksum error is one line on stderr and exit code 2. `drive` needs motion
allowed (`allow_motion: true` in `--lab FILE`, or M3LAB_ALLOW_MOTION=1), is held to the lab's
speed limits, and stops the wheels and leaves the Create passive on any exit it can catch:
SIGINT, SIGTERM, SIGHUP, an error (`m3lab.runtime.safety`).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from typing import TYPE_CHECKING

from m3lab.cli.argtypes import positive_float, positive_int, wheel_velocity
from m3lab.cli.output import print_json, print_table
from m3lab.errors import ConfigError
from m3lab.runtime.motion import MotionLimits, require_motion
from m3lab.runtime.safety import Safeguard

if TYPE_CHECKING:
    from m3lab.drivers.create_oi.device import Create

SPECIAL_RADII = ("straight", "cw", "ccw")  # the OI's special radius values, by name
KEEPALIVE_S = 0.1  # resend the drive command this often, well inside the driver's 0.5 s watchdog


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("create", help="iRobot Create base: sensors and a test drive")
    cmds = parser.add_subparsers(dest="create_command", metavar="ACTION", required=True)

    text = "one reading of every sensor packet, checksummed (stream group 6, or 100 on the Create 2)"
    p = _add(cmds, "sensors", text, cmd_sensors)

    text = "safe mode, drive at a velocity and radius for a duration, then stop"
    p = _add(cmds, "drive", text, cmd_drive)
    p.add_argument("--velocity", type=wheel_velocity, required=True, metavar="MM_S", help="mean wheel velocity, -500..500 mm/s")
    p.add_argument("--radius", type=_radius, required=True, metavar="MM",
                   help="turn radius -2000..2000 mm (positive turns left), or straight, cw, ccw (spin in place)")
    p.add_argument("--duration", type=positive_float, required=True, metavar="S", help="how long to drive, in seconds")
    p.add_argument("--lab", metavar="FILE", help="the lab file: its allow_motion and motion_limits")


def _add(cmds: argparse._SubParsersAction, name: str, text: str, func) -> argparse.ArgumentParser:  # type: ignore[no-untyped-def]
    p = cmds.add_parser(name, help=text, description=text)
    p.add_argument("--port", default=os.environ.get("M3LAB_PORT_CREATE"),
                   help="pyserial URL or device of the Create (default: $M3LAB_PORT_CREATE)")
    p.add_argument("--model", choices=("create1", "create2"), default="create1", help="which Create (sets the baud rate)")
    p.add_argument("--baud", type=positive_int, help="baud rate (default: 57600 for the Create 1, 115200 for the Create 2)")
    p.add_argument("--timeout-s", type=positive_float, default=0.5, metavar="S", help="how long to wait for an answer, s (default 0.5)")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    p.set_defaults(func=func)
    return p


def _radius(text: str) -> int:
    from m3lab.drivers.create_oi import codec

    special = {"straight": codec.RADIUS_STRAIGHT, "cw": codec.RADIUS_SPIN_CW, "ccw": codec.RADIUS_SPIN_CCW}
    if text.lower() in special:
        return special[text.lower()]
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a radius in mm or one of {', '.join(SPECIAL_RADII)}, got {text!r}") from None


def _open(args: argparse.Namespace, limits: MotionLimits | None = None) -> Create:
    from m3lab.drivers.create_oi.device import Create

    if not args.port:
        raise ConfigError("no port: give --port URL or set M3LAB_PORT_CREATE")
    return Create(args.port, args.model, baudrate=args.baud, timeout_s=args.timeout_s,
                  **(limits or MotionLimits()).create_kwargs())


def cmd_sensors(args: argparse.Namespace) -> int:
    from m3lab.drivers.create_oi.device import OI_MODES

    with _open(args) as create:
        values = dict(create.read_all())
    values["oi_mode_name"] = OI_MODES.get(values["oi_mode"], "unknown")
    if args.json:
        print_json(values)
    else:
        print_table(["packet", "value"], list(values.items()))
    return 0


def _follow_stream(create: Create, until: float, timeout_s: float) -> None:
    """Consume stream frames until `until`; a silent stream raises, and `with` then stops the wheels."""
    while time.monotonic() < until:
        create.next_reading(timeout_s)


def cmd_drive(args: argparse.Namespace) -> int:
    from m3lab.drivers.create_oi import codec

    codec.drive(args.velocity, args.radius)  # checks the ranges before anything moves
    if args.duration < 0 or not math.isfinite(args.duration):
        raise ConfigError(f"--duration {args.duration} must be a finite number of seconds >= 0")
    limits = require_motion("m3lab create drive", args.lab)
    with Safeguard() as guard, _open(args, limits) as create:
        guard.watch(create)
        create.safe()
        create.stream()
        end = time.monotonic() + args.duration
        print(f"driving {args.velocity} mm/s, radius {args.radius} mm, for {args.duration} s", file=sys.stderr)
        while time.monotonic() < end:
            create.drive_oi(args.velocity, args.radius)
            _follow_stream(create, min(end, time.monotonic() + KEEPALIVE_S), args.timeout_s)
        create.stop()
        _follow_stream(create, time.monotonic() + 0.1, args.timeout_s)
        pose, stats = create.pose, create.stream_stats
    result = {
        "velocity_mm_s": args.velocity,
        "radius_mm": args.radius,
        "duration_s": args.duration,
        "x_mm": round(pose.x * 1000.0, 1),
        "y_mm": round(pose.y * 1000.0, 1),
        "yaw_deg": round(math.degrees(pose.yaw), 2),
        "frames": stats.frames_ok,
        "bad_frames": stats.frames_bad,
    }
    if args.json:
        print_json(result)
    else:
        print_table(["quantity", "value"], list(result.items()))
    return 0

"""`m3lab behave align`: run a behaviour state machine on a robot's devices.

`align` squares the robot up to the flat face ahead (a parts cache, the structure's base) with
its laser and stops at `--target-m` from it. It drives the Create, so Ctrl-C or any error stops
the wheels before the process exits. Exit 0 when aligned, 1 when the behaviour failed (the
face was lost or the time ran out), 2 for bad input or a device that does not answer.
"""

from __future__ import annotations

import argparse
import os
import sys

from m3lab.behaviours.align import AlignSettings, LrfAlign
from m3lab.behaviours.lrf_face import Face
from m3lab.behaviours.runner import run_alignment
from m3lab.cli.output import print_json, print_table
from m3lab.drivers.create_oi.device import Create
from m3lab.drivers.urg_lrf.device import Urg
from m3lab.errors import ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("behave", help="run a behaviour state machine (LRF alignment) on a robot's devices")
    cmds = parser.add_subparsers(dest="behaviour", metavar="BEHAVIOUR", required=True)
    text = "square up to the face ahead with the laser and stop at a set distance from it (drives the Create)"
    p = cmds.add_parser("align", help=text, description=text)
    p.add_argument("--create", default=os.environ.get("M3LAB_PORT_CREATE"),
                   help="pyserial URL or device of the Create (default: $M3LAB_PORT_CREATE)")
    p.add_argument("--urg", default=os.environ.get("M3LAB_PORT_URG"),
                   help="pyserial URL or device of the URG (default: $M3LAB_PORT_URG)")
    p.add_argument("--model", choices=("create1", "create2"), default="create1", help="which Create")
    p.add_argument("--target-m", type=float, default=AlignSettings.target_m,
                   help=f"laser-to-face distance to stop at, m (default {AlignSettings.target_m})")
    p.add_argument("--timeout-s", type=float, default=AlignSettings.timeout_s,
                   help=f"give up after this long, s (default {AlignSettings.timeout_s:g})")
    p.add_argument("--json", action="store_true", help="print the outcome as JSON on stdout")
    p.set_defaults(func=cmd_align)


def cmd_align(args: argparse.Namespace) -> int:
    settings = AlignSettings(target_m=args.target_m, timeout_s=args.timeout_s)  # checked before anything moves
    for name in ("create", "urg"):
        if not getattr(args, name):
            raise ConfigError(f"no {name} port: give --{name} URL or set M3LAB_PORT_{name.upper()}")
    shown = [""]

    def progress(machine: LrfAlign, face: Face | None) -> None:
        if machine.state != shown[0]:
            shown[0] = machine.state
            seen = "no face" if face is None else f"face at {face.distance_m:.3f} m, {face.yaw_rad:+.3f} rad"
            print(f"align: {machine.state} ({seen})", file=sys.stderr)

    with Create(args.create, args.model) as create, Urg(args.urg, sync_clock=False) as urg:
        create.safe()
        outcome = run_alignment(create, urg, settings, on_scan=progress)
    result = outcome.to_json()
    if args.json:
        print_json(result)
    else:
        face = result.pop("face") or {}
        print_table(["quantity", "value"], [*result.items(), *((f"face {k}", v) for k, v in face.items())])
    if not outcome.aligned:
        print(f"m3lab behave align: not aligned: {outcome.reason}", file=sys.stderr)
        return 1
    return 0

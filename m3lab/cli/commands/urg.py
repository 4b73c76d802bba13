"""`m3lab urg info|scan --port URL`: the Hokuyo URG's identity and one scan, in the sensor's units."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from m3lab.cli.argtypes import positive_int
from m3lab.cli.output import print_json, print_table
from m3lab.drivers.urg_lrf import Urg
from m3lab.drivers.urg_lrf.device import DEFAULT_BAUD


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("urg", help="Hokuyo URG laser range finder diagnostics (SCIP 2.0)")
    commands = parser.add_subparsers(dest="urg_command", metavar="COMMAND", required=True)
    info = commands.add_parser("info", help="the VV and PP values: vendor, product, firmware, range and step limits")
    scan = commands.add_parser("scan", help="one scan (GD) from AMIN to AMAX, ranges in mm, angles in radians")
    for p in (info, scan):
        p.add_argument("--port", required=True, help="pyserial URL: /dev/ttyACM0, a simulator's pty, replay://FILE.jsonl, …")
        p.add_argument("--baud", type=positive_int, default=DEFAULT_BAUD, help=f"baud rate (default {DEFAULT_BAUD})")
        p.add_argument("--probe-bauds", action="store_true", help="also try 19200, 57600 and 115200 baud")
        p.add_argument("--json", action="store_true", help="print JSON on stdout")
    info.set_defaults(func=run_info)
    scan.set_defaults(func=run_scan)


def _open(args: argparse.Namespace) -> Urg:
    return Urg(args.port, args.baud, probe_bauds=args.probe_bauds, sync_clock=False)


def run_info(args: argparse.Namespace) -> int:
    with _open(args) as urg:
        assert urg.info is not None
        data = urg.info.to_json()
    if args.json:
        print_json(data)
    else:
        print_table(["field", "value"], [[k, v] for k, v in data.items()])
    return 0


def run_scan(args: argparse.Namespace) -> int:
    with _open(args) as urg:
        scan = urg.scan()
    data = {
        "timestamp_ms": int(scan.timestamp_ms),
        "ranges_mm": [int(v) for v in scan.ranges_mm],
        "angles_rad": [float(a) for a in scan.angles],
    }
    if args.json:
        print_json(data)
        return 0
    valid = np.isfinite(scan.ranges)
    print(f"time stamp {scan.timestamp_ms} ms, {scan.ranges_mm.size} steps, {int(valid.sum())} ranges, "
          f"{int((~valid).sum())} error codes", file=sys.stderr)
    rows = [[int(s), f"{np.degrees(a):.2f}", int(r)] for s, a, r in zip(scan.steps, scan.angles, scan.ranges_mm)]
    print_table(["step", "angle_deg", "range_mm"], rows)
    return 0

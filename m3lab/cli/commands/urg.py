"""`m3lab urg info|scan --port URL`: the Hokuyo URG's identity and one scan, in the sensor's units."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from m3lab.cli.argtypes import positive_int
from m3lab.cli.output import print_json, print_table
from m3lab.cli.paths import prepare_output
from m3lab.errors import ConfigError

if TYPE_CHECKING:
    from m3lab.drivers.urg_lrf import Urg
    from m3lab.drivers.urg_lrf.device import Scan


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("urg", help="Hokuyo URG laser range finder diagnostics (SCIP 2.0)")
    parser.defer(_add_actions)


def _add_actions(parser: argparse.ArgumentParser) -> None:
    from m3lab.drivers.urg_lrf.device import DEFAULT_BAUD

    commands = parser.add_subparsers(dest="urg_command", metavar="COMMAND", required=True)
    info = commands.add_parser("info", help="the VV and PP values: vendor, product, firmware, range and step limits")
    scan = commands.add_parser("scan", help="one scan (GD) from AMIN to AMAX, ranges in mm, angles in radians")
    for p in (info, scan):
        p.add_argument("--port", default=os.environ.get("M3LAB_PORT_URG"),
                       help="pyserial URL: /dev/ttyACM0, a simulator's pty, replay://FILE.jsonl, … "
                            "(default: $M3LAB_PORT_URG)")
        p.add_argument("--baud", type=positive_int, default=DEFAULT_BAUD, help=f"baud rate (default {DEFAULT_BAUD})")
        p.add_argument("--probe-bauds", action="store_true", help="also try 19200, 57600 and 115200 baud")
        p.add_argument("--json", action="store_true", help="print JSON on stdout")
    scan.add_argument("--plot", metavar="FILE.png", help="draw the scan seen from above, REP-103 axes (x forward, y left)")
    scan.add_argument("--overwrite", action="store_true", help="replace the --plot file if it exists")
    info.set_defaults(func=run_info)
    scan.set_defaults(func=run_scan)


def _open(args: argparse.Namespace) -> Urg:
    from m3lab.drivers.urg_lrf import Urg

    if not args.port:
        raise ConfigError("no port: give --port URL or set M3LAB_PORT_URG")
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
    import numpy as np

    if args.plot:
        prepare_output(args.plot, overwrite=args.overwrite, flag="--plot")
    with _open(args) as urg:
        scan = urg.scan()
    if args.plot:
        draw_scan(scan, Path(args.plot), f"{urg.info.product if urg.info else 'URG'}, time stamp {scan.timestamp_ms} ms")
        print(f"drew {args.plot}", file=sys.stderr)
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


def draw_scan(scan: Scan, path: Path, title: str) -> None:
    """The scan from above in the sensor's REP-103 frame: x forward (up the page), y left (to the
    left), one dot per range, rays greyed where the sensor gave an error code."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    valid = np.isfinite(scan.ranges)
    x = scan.ranges[valid] * np.cos(scan.angles[valid])
    y = scan.ranges[valid] * np.sin(scan.angles[valid])
    fig = Figure(figsize=(7, 7), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    reach = float(np.nanmax(scan.ranges)) if valid.any() else 1.0
    for a in scan.angles[~valid]:  # where the sensor saw nothing usable
        ax.plot([0, reach * np.sin(a)], [0, reach * np.cos(a)], color="0.85", lw=0.5, zorder=1)
    ax.scatter(y, x, s=3, color="tab:blue", zorder=3, label=f"{int(valid.sum())} ranges")
    ax.plot([0], [0], marker="^", color="tab:red", markersize=10, linestyle="", zorder=4, label="sensor, facing +x")
    ax.set_xlabel("y, left (m)")
    ax.set_ylabel("x, forward (m)")
    ax.invert_xaxis()  # +y is to the left of a sensor looking up the page
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(f"{title}\n{scan.ranges_mm.size} steps, {int((~valid).sum())} error codes (grey rays)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)

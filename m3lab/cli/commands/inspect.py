"""`m3lab inspect views|simulate`: section 3.4's inspection of the structure from Kinect views.

`views DIR` inspects what the scan patrol saved (`m3lab behave patrol --kinect ... --out DIR`);
`simulate` renders such a directory on the simulated testbed, with tiles left out, to try it.
"""

from __future__ import annotations

import argparse
import sys

from m3lab.cli.argtypes import nonnegative_float, positive_float, positive_int, seed
from m3lab.cli.ids import parse_id_ranges
from m3lab.cli.output import print_json, print_table
from m3lab.cli.paths import prepare_output
from m3lab.errors import ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("inspect", help="inspect the structure from Kinect views: present, missing, occluded tiles")
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)

    views = actions.add_parser("views", help="inspect a directory of views saved by the scan patrol")
    views.add_argument("dir", metavar="DIR", help="views.json and depth_NN.npy, as `m3lab behave patrol --out` writes them")
    views.add_argument("--structure", required=True, metavar="S", help="structure file or built-in name (testbed, cube:N, ...)")
    views.add_argument("--built", metavar="IDS", help="the tiles believed placed, like 1-9,12 (default: all)")
    views.add_argument("--calibration", metavar="KINECT.yaml", help="Kinect intrinsics and depth model (default: Burrus's values)")
    views.add_argument("--kinect-mount", default=None, metavar="X,Y,Z,PITCH_DEG",
                       help="the Kinect on base_link at tilt 0: forward, left, height (m), pitch down (deg); default 0.10,0,0.55,30")
    views.add_argument("--plot", metavar="FILE.png", help="draw each view with its tiles coloured by state")
    views.add_argument("--overwrite", action="store_true", help="replace the --plot file if it exists")
    views.add_argument("--json", action="store_true", help="print the result as JSON")
    views.set_defaults(func=run_views)

    sim = actions.add_parser("simulate", help="render patrol views of a structure with some tiles missing")
    sim.add_argument("--structure", required=True, metavar="S", help="structure file or built-in name")
    sim.add_argument("--out", required=True, metavar="DIR", help="empty directory to write the views into")
    sim.add_argument("--missing", default="", metavar="IDS", help="tiles left out of the real structure, like 9,11")
    sim.add_argument("--views", type=positive_int, default=6, metavar="N", help="viewpoints around the structure (default: %(default)s)")
    sim.add_argument("--radius-m", type=positive_float, default=0.8, help="viewpoints' distance from the centre (default: %(default)s)")
    sim.add_argument("--kinect-mount", default=None, metavar="X,Y,Z,PITCH_DEG", help="as for `inspect views`")
    sim.add_argument("--position-error-m", type=nonnegative_float, default=0.02, help="RMS error of the believed positions (default: %(default)s)")
    sim.add_argument("--yaw-error-deg", type=nonnegative_float, default=3.0, help="sigma of the believed yaw (default: %(default)s)")
    sim.add_argument("--seed", type=seed, default=0, help="seed of the pose errors and the sensor noise (default 0)")
    sim.add_argument("--json", action="store_true", help="print what was written as JSON")
    sim.set_defaults(func=run_simulate)


def _ids(text: str | None, where: str) -> list[int] | None:
    return None if text is None else parse_id_ranges(text, where)


def _mount(text: str | None):
    from m3lab.perception.inspection.views import KinectMount

    return KinectMount() if text is None else KinectMount.parse(text)


def run_views(args: argparse.Namespace) -> int:
    from m3lab.drivers.kinect_freenect.calibration import KinectCalibration
    from m3lab.perception.inspection import VirtualStructure, inspect_views, sensing_vector
    from m3lab.perception.inspection.views import load_views
    from m3lab.structure.loader import load_structure

    if args.plot:
        prepare_output(args.plot, overwrite=args.overwrite, flag="--plot")
    structure = load_structure(args.structure)
    mount = _mount(args.kinect_mount)
    calibration = KinectCalibration.load(args.calibration)
    virtual = VirtualStructure(structure, _ids(args.built, "--built"))
    views = load_views(args.dir, calibration)
    print(f"inspect: {len(views)} views of {structure.name} ({len(virtual.tiles)} tiles believed built)", file=sys.stderr)
    pairs = [(v.depth_m, mount.T_world_camera(v.believed_pose, v.tilt_deg)) for v in views]
    done, merged = inspect_views(pairs, virtual, calibration)
    if args.plot:
        from m3lab.perception.inspection.plot import save_inspection_plot

        save_inspection_plot(args.plot, [d for d, _ in pairs], done, virtual, calibration)
    result = {
        "structure": structure.name,
        "tiles": {str(t): s.value for t, s in sorted(merged.items())},
        "sensing_vector": {str(t): q for t, q in sensing_vector(merged).items()},
        "missing": [t for t, s in sorted(merged.items()) if s.value == "missing"],
        "views": [dict(index=v.index, **d.to_json()) for v, d in zip(views, done)],
    }
    if args.json:
        print_json(result)
        return 0
    rows = []
    for t, state in sorted(merged.items()):
        per_view = " ".join(d.states[t].value[0] for d in done)
        rows.append((t, structure.tiles[t].type, state.value, per_view))
    print_table(["tile", "type", "state", "per view (p/m/o)"], rows)
    for v, d in zip(views, done):
        note = "" if d.aligned else " NOT ALIGNED: left out (is the pose guess within 20 cm and 12 degrees?)"
        print(f"view {v.index}: {d.candidates} candidate points, alignment {d.alignment:.2f}, ICP fitness {d.icp_fitness:.2f},"
              f" RMS {d.icp_rmse_m * 1000:.1f} mm{note}")
    print(f"missing: {', '.join(map(str, result['missing'])) or 'none'}")
    return 0


def run_simulate(args: argparse.Namespace) -> int:
    from m3lab.perception.inspection.views import simulate_views
    from m3lab.structure.loader import load_structure

    if args.views < 1:
        raise ConfigError(f"--views {args.views}: need at least 1")
    structure = load_structure(args.structure)
    truth = simulate_views(structure, args.out, _ids(args.missing, "--missing") or [], args.views, args.radius_m,
                           _mount(args.kinect_mount), args.position_error_m, args.yaw_error_deg, args.seed)
    if args.json:
        print_json({"out": args.out, **truth})
    else:
        print(f"wrote {len(truth['views'])} views of {structure.name} to {args.out}"
              f" (missing: {', '.join(map(str, truth['missing'])) or 'none'})")
    return 0

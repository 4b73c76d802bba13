"""`m3lab kinect grab|show|render|calibration-template`: record a Kinect v1, look at a recording,
make a synthetic one, or start a calibration file.

Recordings are libfreenect's fakenect directories, so `fakenect-record` output works here and
m3lab's recordings replay in fakenect.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from m3lab.cli.argtypes import finite_float, nonnegative_int, positive_float, positive_int, seed
from m3lab.cli.output import print_json
from m3lab.cli.paths import prepare_output
from m3lab.errors import ConfigError, M3labError

if TYPE_CHECKING:
    import numpy as np

    from m3lab.calibration.floor import FloorCalibration
    from m3lab.drivers.kinect_freenect.frame import KinectFrame


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("kinect", help="Kinect v1: grab frames, show a recording, render a synthetic one")
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)

    grab = actions.add_parser("grab", help="record frames from a Kinect into a fakenect directory")
    grab.add_argument("--out", required=True, metavar="DIR", help="directory to record into (must be empty unless --overwrite)")
    grab.add_argument("--frames", type=positive_int, default=1, metavar="N", help="number of frames (default: %(default)s)")
    grab.add_argument("--port", default=os.environ.get("M3LAB_PORT_KINECT", "kinect://0"), metavar="kinect://N",
                      help="which Kinect: kinect://N on USB, or kinect+tcp://HOST:PORT served by the simulated lab "
                      "(default: $M3LAB_PORT_KINECT, else kinect://0)")
    grab.add_argument("--tilt", type=finite_float, metavar="DEG", help="move the tilt motor to this angle first (up is positive)")
    grab.add_argument("--no-rgb", action="store_true", help="record depth (and tilt) only")
    grab.add_argument("--overwrite", action="store_true", help="replace the recording already in DIR")
    grab.add_argument("--json", action="store_true", help="print a summary as JSON")
    grab.set_defaults(func=run_grab)

    show = actions.add_parser("show", help="draw a recorded frame: the depth image and its point cloud")
    show.add_argument("dir", metavar="DIR", help="a fakenect recording")
    show.add_argument("--plot", required=True, metavar="FILE.png", help="the picture to draw")
    show.add_argument("--frame", type=nonnegative_int, default=0, metavar="K", help="which depth frame (default: the first)")
    show.add_argument("--calibration", metavar="KINECT.yaml", help="Kinect intrinsics and depth model (default: Burrus's values)")
    show.add_argument("--floor", metavar="FLOOR.yaml", help="a floor calibration: draw the cloud in the floor frame (z up)")
    show.add_argument("--overwrite", action="store_true", help="replace FILE.png if it exists")
    show.add_argument("--json", action="store_true", help="print frame statistics as JSON")
    show.set_defaults(func=run_show)

    template = actions.add_parser("calibration-template", help="write the default Kinect calibration file, to edit with your Kinect's values")
    template.add_argument("--out", required=True, metavar="FILE", help="YAML file to write")
    template.add_argument("--overwrite", action="store_true", help="replace FILE if it exists")
    template.set_defaults(func=run_template)

    render = actions.add_parser("render", help="render a synthetic recording with the virtual Kinect (floor and boxes)")
    render.add_argument("--out", required=True, metavar="DIR", help="directory to write (must be empty unless --overwrite)")
    render.add_argument("--frames", type=positive_int, default=3, metavar="N", help="number of frames (default: %(default)s)")
    render.add_argument("--height", type=positive_float, default=0.6, help="optical centre above the floor, m (default: %(default)s)")
    render.add_argument("--pitch", type=finite_float, default=25.0, help="pitch down of the mount at tilt 0, degrees (default: %(default)s)")
    render.add_argument("--roll", type=finite_float, default=0.0, help="roll, degrees (default: %(default)s)")
    render.add_argument("--tilt", type=finite_float, default=0.0, help="tilt motor angle, degrees, up positive: the view pitches down by pitch - tilt (default: %(default)s)")
    render.add_argument("--box", action="append", default=[], metavar="X,Y,Z,SX,SY,SZ", help="a box (centre and size, m, floor frame; repeatable)")
    render.add_argument("--no-noise", action="store_true", help="the ideal sensor: quantized, no noise or dropouts")
    render.add_argument("--seed", type=seed, default=0, help="noise seed (default: %(default)s)")
    render.add_argument("--overwrite", action="store_true", help="replace the recording already in DIR")
    render.add_argument("--json", action="store_true", help="print the true pose and floor plane as JSON")
    render.set_defaults(func=run_render)


#: the files of a fakenect recording (what `--overwrite` may replace; anything else in DIR is refused)
RECORDING_FILES = ("INDEX.txt", "*.pgm", "*.ppm", "*.dump")


def _recording_dir(out: str, overwrite: bool) -> Path:
    """Check --out DIR before any device is touched; with --overwrite, clear the old recording in it."""
    directory = prepare_output(out, overwrite=overwrite, directory=True)
    if overwrite and directory.is_dir():
        ours = {p for pattern in RECORDING_FILES for p in directory.glob(pattern)}
        others = sorted(p.name for p in directory.iterdir() if p not in ours)
        if others:
            raise ConfigError(f"--out {directory}: holds files that are not a recording ({', '.join(others[:3])}); "
                              "choose another DIR")
        for path in ours:
            path.unlink()
    return directory


def _usb_index(port: str) -> int:
    """N of `kinect://N`, the form of --port for a Kinect on USB."""
    index = port.removeprefix("kinect://")
    if index == port or not index.isdigit():
        raise ConfigError(f"--port {port!r}: expected kinect://N (e.g. kinect://0) or a served Kinect, kinect+tcp://HOST:PORT")
    return int(index)


def _live_kinect(port: str, rgb: bool):  # type: ignore[no-untyped-def]
    """The Kinect of --port: on USB (`kinect://N`) or served (`kinect+tcp://HOST:PORT`, the simulated lab's)."""
    from m3lab.drivers.kinect_freenect.stream import StreamKinect, is_stream_url

    if is_stream_url(port):
        return StreamKinect(port, "11bit", rgb)
    from m3lab.drivers.kinect_freenect.device import FreenectKinect

    return FreenectKinect(_usb_index(port), "11bit", rgb=rgb)


def _positive(value: int, name: str) -> int:
    if value < 1:
        raise ConfigError(f"{name} must be at least 1, got {value}")
    return value


def run_grab(args: argparse.Namespace) -> int:
    from m3lab.drivers.kinect_freenect.fakenect import FakenectWriter
    from m3lab.drivers.kinect_freenect.stream import is_stream_url

    count = _positive(args.frames, "--frames")
    if not is_stream_url(args.port):
        _usb_index(args.port)  # a bad --port is refused before the output is touched
    writer = FakenectWriter(_recording_dir(args.out, args.overwrite))  # refuse before touching the device
    with _live_kinect(args.port, rgb=not args.no_rgb) as kinect:
        if args.tilt is not None:
            kinect.set_tilt(args.tilt)
            time.sleep(1.5)  # the motor needs about a second to settle
        tilts = []
        for n in range(count):
            frame = kinect.grab()
            writer.write_frame(frame)
            tilts.append(frame.tilt_deg)
            print(f"\rgrabbed {n + 1}/{count}", end="", file=sys.stderr, flush=True)
        print(file=sys.stderr)
    summary = {"out": str(args.out), "frames": count, "tilt_deg": tilts}
    print_json(summary) if args.json else print(f"recorded {count} frame(s) into {args.out}")
    return 0


def run_show(args: argparse.Namespace) -> int:
    import numpy as np

    from m3lab.calibration.floor import FloorCalibration
    from m3lab.drivers.kinect_freenect.calibration import KinectCalibration
    from m3lab.drivers.kinect_freenect.fakenect import FakenectReader
    from m3lab.drivers.kinect_freenect.pointcloud import depth_to_points

    out = prepare_output(args.plot, overwrite=args.overwrite, flag="--plot")
    calibration = KinectCalibration.load(args.calibration)
    reader = FakenectReader(args.dir)
    frame = next((f for k, f in enumerate(reader.frames()) if k == args.frame), None)
    if frame is None:
        raise M3labError(f"{args.dir} has {len(reader)} depth frame(s); there is no frame {args.frame}")
    depth = frame.depth_metres(calibration)
    points = depth_to_points(depth, calibration.intrinsics(frame.intrinsics_mode))
    floor = FloorCalibration.load(args.floor) if args.floor else None
    if floor is not None and frame.tilt_deg is not None and floor.tilt_deg is not None:
        floor = floor.at_tilt(frame.tilt_deg)
    _draw(out, frame, depth, points, floor)
    valid = np.isfinite(depth)
    stats = {
        "frame": args.frame,
        "timestamp": frame.timestamp,
        "time": frame.time,
        "tilt_deg": frame.tilt_deg,
        "valid_fraction": float(valid.mean()),
        "depth_min": float(np.nanmin(depth)) if valid.any() else None,
        "depth_median": float(np.nanmedian(depth)) if valid.any() else None,
        "depth_max": float(np.nanmax(depth)) if valid.any() else None,
        "points": int(len(points)),
        "plot": str(out),
    }
    if args.json:
        print_json(stats)
    else:
        print(f"frame {args.frame}: {stats['points']} points, {100 * stats['valid_fraction']:.1f}% valid, tilt {frame.tilt_deg} deg -> {out}")
    return 0


def _draw(out: Path, frame: KinectFrame, depth: np.ndarray, points: np.ndarray, floor: FloorCalibration | None) -> None:
    """Depth image, top view and 3-D scatter of the cloud (floor frame if calibrated), and RGB if recorded."""
    import matplotlib

    from m3lab.drivers.kinect_freenect.pointcloud import transform_points

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sample = points[:: max(1, len(points) // 20000)]
    panels = 4 if frame.rgb is not None else 3
    fig = plt.figure(figsize=(5 * panels, 5))
    if frame.rgb is not None:
        rgb = fig.add_subplot(1, panels, panels)
        rgb.imshow(frame.rgb)
        rgb.set_title("RGB")
        rgb.set_axis_off()
    ax = fig.add_subplot(1, panels, 1)
    shown = ax.imshow(depth, cmap="viridis")
    fig.colorbar(shown, ax=ax, label="depth z (m)")
    ax.set_title(f"depth, tilt {frame.tilt_deg} deg")
    ax.set_axis_off()
    if floor is not None:
        world = transform_points(sample, floor.T_world_camera())
        x, y, z, frame_name = world[:, 0], world[:, 1], world[:, 2], "floor frame (z up)"
    else:  # optical frame shown in REP-103 axes: forward = z, left = -x, up = -y
        x, y, z, frame_name = sample[:, 2], -sample[:, 0], -sample[:, 1], "camera (forward/left/up)"
    top = fig.add_subplot(1, panels, 2)
    top.scatter(y, x, c=z, s=0.3, cmap="viridis")
    top.set_xlabel("left (m)")
    top.set_ylabel("forward (m)")
    top.invert_xaxis()
    top.set_aspect("equal")
    top.set_title(f"top view, {frame_name}")
    side = fig.add_subplot(1, panels, 3, projection="3d")
    side.scatter(x, y, z, c=z, s=0.2, cmap="viridis")
    side.set_xlabel("x (m)")
    side.set_ylabel("y (m)")
    side.set_zlabel("z (m)")
    side.set_title("point cloud")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)


def run_template(args: argparse.Namespace) -> int:
    from m3lab.drivers.kinect_freenect.calibration import KinectCalibration

    out = prepare_output(args.out, overwrite=args.overwrite)
    KinectCalibration().save(out)
    print(f"wrote the default calibration (Burrus depth/RGB, libfreenect registered) to {out}")
    return 0


def _parse_box(text: str) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 6 or min(values[3:]) <= 0:
        raise ConfigError(f"--box {text!r}: expected X,Y,Z,SX,SY,SZ in metres with positive sizes")
    return (values[0], values[1], values[2]), (values[3], values[4], values[5])


def run_render(args: argparse.Namespace) -> int:
    from m3lab.drivers.kinect_freenect.fakenect import FakenectWriter
    from m3lab.drivers.kinect_freenect.pose import floor_plane_in_optical, kinect_pose
    from m3lab.perception.kinect_render import KinectNoise, KinectScene, VirtualKinect

    count = _positive(args.frames, "--frames")
    if args.height <= 0:
        raise ConfigError(f"--height must be positive, got {args.height}")
    boxes = [_parse_box(b) for b in args.box]
    writer = FakenectWriter(_recording_dir(args.out, args.overwrite))
    scene = KinectScene()
    scene.add_floor()
    for i, (centre, size) in enumerate(boxes):
        scene.add_box(centre, size, tile_id=i)
    mount = kinect_pose(args.height, math.radians(args.pitch), math.radians(args.roll))
    noise = None if args.no_noise else KinectNoise()
    with VirtualKinect(scene, mount, noise=noise, tilt_deg=args.tilt, rng=args.seed) as kinect:
        for _ in range(count):
            writer.write_frame(kinect.grab())
        T = kinect.T_world_camera
        tilt = kinect.tilt().tilt_deg
    normal, distance = floor_plane_in_optical(T)
    truth = {
        "out": str(args.out),
        "frames": count,
        "height": args.height,
        "mount_pitch_deg": args.pitch,
        "roll_deg": args.roll,
        "tilt_deg": tilt,
        "plane_optical": {"normal": normal.tolist(), "distance": distance},
        "T_world_camera": T.tolist(),
    }
    print_json(truth) if args.json else print(f"rendered {count} frame(s) into {args.out}")
    return 0

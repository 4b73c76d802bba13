"""`m3lab calibrate`: camera intrinsics, camera extrinsics, and (from the Kinect's module) the floor."""

from __future__ import annotations

import argparse
import glob
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from m3lab.cli.argtypes import positive_float, positive_int, probability
from m3lab.cli.output import print_json, print_table
from m3lab.cli.paths import prepare_output
from m3lab.errors import ConfigError

if TYPE_CHECKING:
    import numpy as np


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("calibrate", help="calibrate the cameras and the floor", description=__doc__)
    sub = p.add_subparsers(dest="calibration", metavar="WHAT", required=True)

    i = sub.add_parser(
        "intrinsics",
        help="a camera's intrinsics from board views",
        description="Calibrate a camera's matrix and distortion from views of a ChArUco board or a chessboard. "
        "Refuses too few views, too little image coverage and poorly determined focal lengths.",
    )
    i.add_argument("--images", required=True, help="a glob of the board views, quoted: 'DIR/*.png'")
    i.add_argument("--board", required=True, help="charuco:COLSxROWS:SQUARE:MARKER[:DICT] (squares, m) or chessboard:COLSxROWS:SQUARE (inner corners, m)")
    i.add_argument("--out", required=True, type=Path, help="the calibration file to write")
    i.add_argument("--plot", type=Path, metavar="FILE.png", help="the picture of corners and error vectors (default: OUT with .png)")
    i.add_argument("--overwrite", action="store_true", help="replace OUT and its picture if they exist")
    i.add_argument("--min-views", type=positive_int, default=10, help="fewest views with the board found (default 10)")
    i.add_argument("--min-coverage", type=probability, default=0.5, help="least fraction of the image the corners must cover (default 0.5)")
    i.add_argument("--json", action="store_true", help="print the result as JSON")
    i.set_defaults(func=run_intrinsics)

    e = sub.add_parser(
        "extrinsics",
        help="a camera's pose on the floor from surveyed tags",
        description="Find T_world_camera from tag36h11 tags lying at surveyed floor positions, and report each tag's residual.",
    )
    e.add_argument("--image", required=True, help="one image from the camera showing the surveyed tags")
    e.add_argument("--intrinsics", required=True, type=Path, help="the camera's calibration file (its intrinsics are used)")
    e.add_argument("--survey", required=True, type=Path, help="YAML list of {id, x, y, yaw[, z][, size]} in the floor frame (m, rad)")
    e.add_argument("--tag-size", type=positive_float, help="edge of the tags' black square (m) for entries without size")
    e.add_argument("--out", type=Path, help="the calibration file to write (default: the --intrinsics file, which needs --overwrite)")
    e.add_argument("--plot", type=Path, metavar="FILE.png", help="the picture of tags and residuals (default: OUT with .png)")
    e.add_argument("--overwrite", action="store_true", help="replace OUT and its picture if they exist")
    e.add_argument("--min-tags", type=positive_int, default=3, help="fewest surveyed tags that must be seen (default 3)")
    e.add_argument("--json", action="store_true", help="print the result as JSON")
    e.set_defaults(func=run_extrinsics)

    f = sub.add_parser("floor", help="the Kinect's floor plane (height, pitch, roll)")
    f.defer(_add_floor_arguments)
    f.set_defaults(func=_run_floor)


def _add_floor_arguments(parser: argparse.ArgumentParser) -> None:
    from m3lab.calibration.floor import add_floor_arguments

    add_floor_arguments(parser)


def _run_floor(args: argparse.Namespace) -> int:
    from m3lab.calibration.floor import run_floor

    return run_floor(args)


def _read_gray(path: str) -> np.ndarray:
    import cv2

    image = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise ConfigError(f"cannot read image {path} (missing, or not an image)")
    return image


def _outputs(args: argparse.Namespace, out: Path) -> tuple[Path, Path]:
    """The calibration file and its picture, both checked before any work (refused if they exist)."""
    out = prepare_output(out, overwrite=args.overwrite)
    return out, prepare_output(args.plot or out.with_suffix(".png"), overwrite=args.overwrite, flag="--plot")


def _write_drawing(path: Path, picture: np.ndarray) -> None:
    import cv2

    if not cv2.imwrite(str(path), picture):
        raise ConfigError(f"--plot {path}: cannot write the picture")


def _report_written(out: Path, plot: Path) -> None:
    print(f"wrote {out}", file=sys.stderr)
    print(f"drew {plot}", file=sys.stderr)


def run_intrinsics(args: argparse.Namespace) -> int:
    from m3lab.calibration.boards import parse_board
    from m3lab.calibration.intrinsics import calibrate_intrinsics, draw_intrinsics
    from m3lab.drivers.overhead_cams.calibration_file import save_calibration

    board = parse_board(args.board)
    out, plot = _outputs(args, args.out)
    paths = sorted(glob.glob(args.images))
    if not paths:
        raise ConfigError(f"--images {args.images!r} matches no file")
    images = [(p, _read_gray(p)) for p in paths]
    result = calibrate_intrinsics(images, board, args.min_views, args.min_coverage)
    comment = f"m3lab calibrate intrinsics: {board.describe()}; RMS {result.rms_px:.4f} px over {len(result.views)} views"
    save_calibration(out, result.calibration, comment)
    _write_drawing(plot, draw_intrinsics(result, images[0][1]))
    summary = result.summary() | {"out": str(out), "plot": str(plot)}
    if args.json:
        print_json(summary)
    else:
        K = result.calibration.camera_matrix
        print_table(
            ["rms px", "views", "coverage", "fx", "fy", "cx", "cy"],
            [[f"{result.rms_px:.4f}", len(result.views), f"{result.coverage:.0%}", K[0, 0], K[1, 1], K[0, 2], K[1, 2]]],
        )
        if result.skipped:
            print(f"board not found in {len(result.skipped)} image(s): {', '.join(result.skipped)}", file=sys.stderr)
    _report_written(out, plot)
    return 0


def run_extrinsics(args: argparse.Namespace) -> int:
    import numpy as np

    from m3lab.calibration.extrinsics import calibrate_extrinsics, draw_extrinsics, load_survey
    from m3lab.drivers.overhead_cams.calibration_file import load_calibration, save_calibration

    out, plot = _outputs(args, args.out or args.intrinsics)
    intrinsics = load_calibration(args.intrinsics)
    survey = load_survey(args.survey, args.tag_size)
    image = _read_gray(args.image)
    result = calibrate_extrinsics(image, intrinsics, survey, args.min_tags)
    comment = f"m3lab calibrate extrinsics: {len(result.residuals)} surveyed tags, RMS {result.rms_px:.4f} px"
    save_calibration(out, result.calibration, comment)
    _write_drawing(plot, draw_extrinsics(result, image, survey))
    summary = result.summary() | {"out": str(out), "plot": str(plot)}
    if args.json:
        print_json(summary)
    else:
        print_table(
            ["tag", "reprojection px", "floor error mm", "yaw error deg"],
            [[r.tag_id, f"{r.reprojection_rms_px:.3f}", f"{r.floor_error_m * 1000:.2f}", f"{np.degrees(r.yaw_error_rad):.3f}"] for r in result.residuals],
        )
        if result.missing:
            print(f"surveyed but not seen: {result.missing}", file=sys.stderr)
    _report_written(out, plot)
    return 0

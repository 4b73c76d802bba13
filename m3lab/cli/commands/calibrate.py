"""`m3lab calibrate`: camera intrinsics, camera extrinsics, and (from the Kinect's module) the floor."""

from __future__ import annotations

import argparse
import glob
import sys
from pathlib import Path

import cv2
import numpy as np

from m3lab.cli.argtypes import positive_float, positive_int, probability
from m3lab.cli.output import print_json, print_table
from m3lab.drivers.overhead_cams.calibration_file import keep_existing, load_calibration, save_calibration
from m3lab.errors import ConfigError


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
    i.add_argument("--out", required=True, type=Path, help="the calibration file to write (an existing one is kept as FILE.1, …)")
    i.add_argument("--draw", type=Path, help="the picture of corners and error vectors (default: OUT with .png)")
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
    e.add_argument("--out", type=Path, help="the calibration file to write (default: the --intrinsics file; the old one is kept as FILE.1, …)")
    e.add_argument("--draw", type=Path, help="the picture of tags and residuals (default: OUT with .png)")
    e.add_argument("--min-tags", type=positive_int, default=3, help="fewest surveyed tags that must be seen (default 3)")
    e.add_argument("--json", action="store_true", help="print the result as JSON")
    e.set_defaults(func=run_extrinsics)

    try:
        from m3lab.calibration.floor import add_floor_arguments, run_floor
    except ModuleNotFoundError as exc:
        if exc.name != "m3lab.calibration.floor":
            raise
    else:
        f = sub.add_parser("floor", help="the Kinect's floor plane (height, pitch, roll)")
        add_floor_arguments(f)
        f.set_defaults(func=run_floor)


def _read_gray(path: str) -> np.ndarray:
    image = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise ConfigError(f"cannot read image {path} (missing, or not an image)")
    return image


def _write_drawing(path: Path, picture: np.ndarray) -> Path | None:
    if not path.parent.is_dir():
        raise ConfigError(f"cannot draw {path}: the folder {path.parent} does not exist")
    kept = keep_existing(path)
    if not cv2.imwrite(str(path), picture):
        raise ConfigError(f"cannot write the picture {path}")
    return kept


def _report_written(out: Path, kept: Path | None, draw: Path, kept_draw: Path | None) -> None:
    print(f"wrote {out}" + (f" (the previous file is kept as {kept})" if kept else ""), file=sys.stderr)
    print(f"drew {draw}" + (f" (the previous picture is kept as {kept_draw})" if kept_draw else ""), file=sys.stderr)


def run_intrinsics(args: argparse.Namespace) -> int:
    from m3lab.calibration.boards import parse_board
    from m3lab.calibration.intrinsics import calibrate_intrinsics, draw_intrinsics

    board = parse_board(args.board)
    paths = sorted(glob.glob(args.images))
    if not paths:
        raise ConfigError(f"--images {args.images!r} matches no file")
    images = [(p, _read_gray(p)) for p in paths]
    result = calibrate_intrinsics(images, board, args.min_views, args.min_coverage)
    comment = f"m3lab calibrate intrinsics: {board.describe()}; RMS {result.rms_px:.4f} px over {len(result.views)} views"
    kept = save_calibration(args.out, result.calibration, comment)
    draw = args.draw or args.out.with_suffix(".png")
    kept_draw = _write_drawing(draw, draw_intrinsics(result, images[0][1]))
    summary = result.summary() | {"out": str(args.out), "kept": str(kept) if kept else None, "drawing": str(draw)}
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
    _report_written(args.out, kept, draw, kept_draw)
    return 0


def run_extrinsics(args: argparse.Namespace) -> int:
    from m3lab.calibration.extrinsics import calibrate_extrinsics, draw_extrinsics, load_survey

    intrinsics = load_calibration(args.intrinsics)
    survey = load_survey(args.survey, args.tag_size)
    image = _read_gray(args.image)
    result = calibrate_extrinsics(image, intrinsics, survey, args.min_tags)
    out = args.out or args.intrinsics
    comment = f"m3lab calibrate extrinsics: {len(result.residuals)} surveyed tags, RMS {result.rms_px:.4f} px"
    kept = save_calibration(out, result.calibration, comment)
    draw = args.draw or out.with_suffix(".png")
    kept_draw = _write_drawing(draw, draw_extrinsics(result, image, survey))
    summary = result.summary() | {"out": str(out), "kept": str(kept) if kept else None, "drawing": str(draw)}
    if args.json:
        print_json(summary)
    else:
        print_table(
            ["tag", "reprojection px", "floor error mm", "yaw error deg"],
            [[r.tag_id, f"{r.reprojection_rms_px:.3f}", f"{r.floor_error_m * 1000:.2f}", f"{np.degrees(r.yaw_error_rad):.3f}"] for r in result.residuals],
        )
        if result.missing:
            print(f"surveyed but not seen: {result.missing}", file=sys.stderr)
    _report_written(out, kept, draw, kept_draw)
    return 0

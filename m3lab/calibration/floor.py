"""Floor-plane calibration of the Kinect: the T_f of the paper's section 3.4.1.

RANSAC (open3d `segment_plane`, on a voxel-downsampled cloud) finds the floor in the Kinect's
optical frame; a weighted least-squares refit on every inlier (weights 1/sigma^2 of the Kinect
noise model plus disparity quantization) gives the plane n . p + d = 0, with n pointing up. From
it come the Kinect's height (d), pitch and roll; the yaw and the horizontal position are not
observable from the floor, and come from the overhead localization.

The tilt motor angle of the frames is stored with the calibration: when the motor moves,
`FloorCalibration.at_tilt` rotates the pose about the optical x axis by the difference (the
small offset of the motor's pivot from the optical centre is ignored).

`m3lab calibrate floor --frames DIR [--out FILE] [--json]` is registered by the calibrate
command through `add_floor_arguments` and `run_floor`.
"""

from __future__ import annotations

import argparse
import contextlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from m3lab.cli.argtypes import positive_int
from m3lab import extras
from m3lab.config import Document, load_document, validate
from m3lab.drivers.kinect_freenect.calibration import KinectCalibration
from m3lab.drivers.kinect_freenect.frame import KinectFrame
from m3lab.drivers.kinect_freenect.pointcloud import depth_to_points
from m3lab.drivers.kinect_freenect.pose import R_BODY_OPTICAL, body_rotation, pitch_roll_from_up
from m3lab.drivers.kinect_freenect.source import EndOfRecording, open_kinect
from m3lab.errors import ConfigError, M3labError
from m3lab.schema.kinect import KinectFloorFile

SIGMA0, SIGMA2, Z0 = 0.0012, 0.0019, 0.4  # the Kinect v1 axial noise model (Nguyen et al. 2012)


class CalibrationError(M3labError):
    """The frames do not allow a calibration (no floor found, too few points)."""


@dataclass(frozen=True)
class FloorFitSettings:
    voxel: float = 0.02  # m: downsampling before RANSAC
    max_range: float = 3.5  # m: further points are too noisy and coarsely quantized to help
    ransac_threshold: float = 0.03  # m
    ransac_iterations: int = 500
    refit_sigmas: float = 3.0  # inliers of the refit are within this many noise sigmas
    max_angle_from_up_deg: float = 70.0  # a plane tilted further from optical -y is not the floor (so pitch < ~65 deg)
    min_inliers: int = 500
    seed: int = 0


@dataclass(frozen=True)
class FloorCalibration:
    """The floor in the Kinect's depth optical frame, and the Kinect pose it implies."""

    normal: tuple[float, float, float]  # unit, optical frame, pointing from the floor up
    distance: float  # d in n . p + d = 0: the optical centre's height above the floor, m
    tilt_deg: float | None  # the tilt motor's angle when the frames were taken
    inliers: int
    rms: float  # m, RMS point-to-plane distance of the inliers
    frames: int
    source: str = ""

    @property
    def height(self) -> float:
        return self.distance

    @property
    def pitch(self) -> float:
        return pitch_roll_from_up(np.array(self.normal))[0]

    @property
    def roll(self) -> float:
        return pitch_roll_from_up(np.array(self.normal))[1]

    def T_world_camera(self, x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> np.ndarray:
        """The optical frame's pose in the floor frame, given the overhead system's x, y, yaw."""
        T = np.eye(4)
        T[:3, :3] = body_rotation(self.pitch, self.roll, yaw) @ R_BODY_OPTICAL
        T[:3, 3] = (x, y, self.height)
        return T

    def at_tilt(self, tilt_deg: float) -> FloorCalibration:
        """The calibration after the tilt motor moved to `tilt_deg` (tilt up is positive)."""
        if self.tilt_deg is None:
            raise CalibrationError("this floor calibration has no tilt angle; recalibrate at the new tilt")
        delta = math.radians(tilt_deg - self.tilt_deg)
        c, s = math.cos(delta), math.sin(delta)
        # tilting up turns the optical axis toward -y: R_world_new = R_world_old @ Rx(delta), so
        # world up seen from the new frame is Rx(delta)^T @ n_old
        rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
        normal = rx.T @ np.array(self.normal)
        return FloorCalibration(tuple(normal.tolist()), self.distance, tilt_deg, self.inliers, self.rms, self.frames, self.source)

    def to_dict(self) -> dict[str, Any]:
        return {
            "kinect_floor": {
                "plane_optical": {"normal": list(self.normal), "distance": self.distance},
                "height": self.height,
                "pitch": self.pitch,
                "roll": self.roll,
                "pitch_deg": math.degrees(self.pitch),
                "roll_deg": math.degrees(self.roll),
                "tilt_deg": self.tilt_deg,
                "T_floor_camera": self.T_world_camera().tolist(),
                "inliers": self.inliers,
                "rms": self.rms,
                "frames": self.frames,
                "source": self.source,
            }
        }

    @classmethod
    def from_dict(cls, data: Any, where: str, doc: Document | None = None) -> FloorCalibration:
        """Keys and types are the schema's (m3lab/schema/kinect.py); a schema cannot say that
        the plane's normal is a unit vector, so that is checked here."""
        body = validate(data, KinectFloorFile, where, doc).kinect_floor
        normal = np.array(body.plane_optical.normal, dtype=float)
        if not np.isclose(np.linalg.norm(normal), 1.0, atol=1e-6):
            raise ConfigError(f"{where}.kinect_floor.plane_optical.normal: not a unit vector ({normal.tolist()})")
        return cls(normal=tuple(normal.tolist()), distance=float(body.plane_optical.distance),
                   tilt_deg=None if body.tilt_deg is None else float(body.tilt_deg), inliers=body.inliers,
                   rms=float(body.rms), frames=body.frames, source=body.source)

    @classmethod
    def load(cls, path: str | Path) -> FloorCalibration:
        doc = load_document(path, "Kinect floor calibration")
        return cls.from_dict(doc.data, str(path), doc)


@dataclass
class FloorFit:
    calibration: FloorCalibration
    inlier_mask: np.ndarray  # (H, W) bool over the first frame: pixels on the fitted floor


def _noise_sigma(z: np.ndarray, quant_a: float) -> np.ndarray:
    """Per-point depth uncertainty: the axial noise and the disparity quantization (step a z^2)."""
    step = abs(quant_a) * z**2
    return np.sqrt((SIGMA0 + SIGMA2 * (z - Z0) ** 2) ** 2 + step**2 / 12.0)


def _weighted_plane(columns: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, float]:
    """Weighted total least squares plane through (3, N) points: the scatter's smallest axis."""
    w = weights / weights.sum()
    centroid = columns @ w
    scatter = (columns * w) @ columns.T - np.outer(centroid, centroid)
    _, vectors = np.linalg.eigh(scatter)
    n = vectors[:, 0]
    return n, float(-n @ centroid)


def fit_floor(
    depths_m: Sequence[np.ndarray],
    calibration: KinectCalibration | None = None,
    tilt_deg: float | None = None,
    settings: FloorFitSettings = FloorFitSettings(),
    source: str = "",
    intrinsics_mode: str = "depth",
) -> FloorFit:
    """Fit the floor in one or more depth images (metres, NaN = none) taken from one pose."""
    o3d = extras.require("open3d", "vision")  # here, not at import: `m3lab --help` should not wait for open3d

    if not depths_m:
        raise CalibrationError("no depth frames to fit the floor in")
    cal = calibration or KinectCalibration()
    intr = cal.intrinsics(intrinsics_mode)
    organized = [depth_to_points(np.where(d <= settings.max_range, d, np.nan), intr, organized=True) for d in depths_m]
    points = np.concatenate([p.reshape(-1, 3) for p in organized])
    points = points[np.isfinite(points[:, 2])]
    if len(points) < settings.min_inliers:
        raise CalibrationError(f"only {len(points)} depth points within {settings.max_range} m; no floor to fit")

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    candidates = cloud.voxel_down_sample(settings.voxel)
    o3d.utility.random.seed(settings.seed)
    up_hint = np.array([0.0, -1.0, 0.0])  # optical -y: up for a Kinect standing roughly level
    plane = None
    others: list[tuple[np.ndarray, float]] = []  # walls, box faces: planes that are not the floor
    for _ in range(4):  # the largest plane may be a wall: then look at the next one
        if len(candidates.points) < settings.min_inliers // 10:
            break
        model, inliers = candidates.segment_plane(settings.ransac_threshold, 3, settings.ransac_iterations)
        norm = float(np.linalg.norm(model[:3]))
        n, d = np.array(model[:3]) / norm, model[3] / norm
        is_floor = math.degrees(math.acos(min(1.0, abs(n @ up_hint)))) <= settings.max_angle_from_up_deg
        floor_normal = plane[0] if plane is not None else up_hint
        if plane is None and is_floor:
            plane = (n, d)
        elif len(inliers) >= settings.min_inliers // 10 and abs(n @ floor_normal) < 0.9:
            others.append((n, d))  # a plane that crosses the floor (not a parallel box top)
        candidates = candidates.select_by_index(inliers, invert=True)
        if plane is not None and len(others) >= 2:
            break
    if plane is None:
        raise CalibrationError(f"no plane within {settings.max_angle_from_up_deg} deg of the Kinect's down direction")

    n, d = plane
    columns = np.ascontiguousarray(points.T)  # (3, N): residuals and moments become BLAS products
    sigma = _noise_sigma(columns[2], cal.depth_model.a)
    wide = np.maximum(settings.ransac_threshold, settings.refit_sigmas * sigma)
    # a point that also lies on another plane (where a wall meets the floor) is ambiguous: leave it out
    usable = np.ones(len(sigma), bool)
    for m, e in others:
        usable &= np.abs(m @ columns + e) >= wide
    weights = 1.0 / sigma**2
    for i in range(4):  # refit on all points near the plane, with the noise model's weights
        band = wide if i == 0 else settings.refit_sigmas * sigma  # then narrow it to the noise
        near = (np.abs(n @ columns + d) < band) & usable
        if near.sum() < settings.min_inliers:
            raise CalibrationError(f"the floor has {int(near.sum())} inlier points, fewer than {settings.min_inliers}")
        n, d = _weighted_plane(columns[:, near], weights[near])
    if d < 0:
        n, d = -n, -d
    residual = n @ columns + d
    near = (np.abs(residual) < band) & usable
    residual = residual[near]
    first = organized[0].reshape(-1, 3)
    first_sigma = _noise_sigma(np.nan_to_num(first[:, 2], nan=1.0), cal.depth_model.a)
    with np.errstate(invalid="ignore"):
        mask = np.abs(first @ n + d) < settings.refit_sigmas * first_sigma
    result = FloorCalibration(
        normal=tuple(float(v) for v in n),
        distance=float(d),
        tilt_deg=tilt_deg,
        inliers=int(near.sum()),
        rms=float(np.sqrt(np.mean(residual**2))),
        frames=len(depths_m),
        source=source,
    )
    return FloorFit(result, mask.reshape(intr.height, intr.width))


def fit_floor_frames(
    frames: Sequence[KinectFrame], calibration: KinectCalibration | None = None, settings: FloorFitSettings = FloorFitSettings(), source: str = ""
) -> FloorFit:
    """Fit the floor in Kinect frames; they must share one tilt angle (the motor did not move)."""
    cal = calibration or KinectCalibration()
    tilts = sorted({f.tilt_deg for f in frames if f.tilt_deg is not None})
    if len(tilts) > 1:
        raise CalibrationError(f"the frames were taken at different tilt angles {tilts} deg; use frames from one tilt")
    modes = {f.intrinsics_mode for f in frames}
    if len(modes) > 1:
        raise CalibrationError(f"the frames mix depth formats {sorted(modes)}")
    return fit_floor(
        [f.depth_metres(cal) for f in frames], cal, tilts[0] if tilts else None, settings, source, modes.pop() if modes else "depth"
    )


# --- output files -----------------------------------------------------------------------


def draw_inliers(depth_m: np.ndarray, mask: np.ndarray, calibration: FloorCalibration) -> np.ndarray:
    """The depth image in grey, floor inliers tinted green, no-data black, with the pose as text."""
    import cv2

    valid = np.isfinite(depth_m)
    grey = np.zeros(depth_m.shape, np.uint8)
    if valid.any():
        lo, hi = np.nanpercentile(depth_m, [1, 99])
        grey[valid] = np.clip(255 - (depth_m[valid] - lo) / max(hi - lo, 1e-6) * 200, 40, 255).astype(np.uint8)
    image = cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)
    tint = mask & valid
    image[tint] = (0.4 * image[tint] + 0.6 * np.array([60, 200, 60])).astype(np.uint8)
    lines = [
        f"height {calibration.height:.4f} m  pitch {math.degrees(calibration.pitch):.2f} deg  roll {math.degrees(calibration.roll):.2f} deg",
        f"inliers {calibration.inliers}  rms {calibration.rms * 1000:.1f} mm  tilt {calibration.tilt_deg} deg",
    ]
    for i, text in enumerate(lines):
        cv2.putText(image, text, (8, 20 + 20 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 255), 1, cv2.LINE_AA)
    return image


# --- the `m3lab calibrate floor` subcommand ----------------------------------------------


def add_floor_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--kinect", required=True, metavar="DIR|kinect://N", help="a fakenect recording (INDEX.txt, d-*.pgm, a-*.dump), or kinect://N for a live Kinect")
    parser.add_argument("--out", default="kinect-floor.yaml", metavar="FILE", help="calibration to write (default: %(default)s)")
    parser.add_argument("--plot", metavar="FILE.png", help="picture of the floor inliers (default: FILE with .png)")
    parser.add_argument("--overwrite", action="store_true", help="replace FILE and its picture if they exist")
    parser.add_argument("--calibration", metavar="KINECT.yaml", help="Kinect intrinsics and depth model (default: Burrus's values)")
    parser.add_argument("--max-frames", type=positive_int, default=10, metavar="N", help="use at most N depth frames (default: %(default)s)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON on stdout")


def run_floor(args: argparse.Namespace) -> int:
    from m3lab.cli.output import print_json

    calibration = KinectCalibration.load(args.calibration)
    if args.max_frames < 1:
        raise ConfigError(f"--max-frames must be at least 1, got {args.max_frames}")
    from m3lab.cli.paths import prepare_output

    out = prepare_output(args.out, overwrite=args.overwrite)
    image_path = prepare_output(args.plot or out.with_suffix(".png"), overwrite=args.overwrite, flag="--plot")
    frames: list[KinectFrame] = []
    with contextlib.closing(open_kinect(args.kinect, rgb=False)) as source:
        try:
            while len(frames) < args.max_frames:
                frames.append(source.grab())
        except EndOfRecording:
            pass
    if not frames:
        raise CalibrationError(f"{args.kinect} holds no depth frames")
    fit = fit_floor_frames(frames, calibration, source=str(args.kinect))
    out.write_text(yaml.safe_dump(fit.calibration.to_dict(), sort_keys=False))
    import cv2

    cv2.imwrite(str(image_path), draw_inliers(frames[0].depth_metres(calibration), fit.inlier_mask, fit.calibration))
    c = fit.calibration
    if args.json:
        print_json({**c.to_dict()["kinect_floor"], "out": str(out), "plot": str(image_path)})
    else:
        print(
            f"floor: height {c.height:.4f} m, pitch {math.degrees(c.pitch):.2f} deg, roll {math.degrees(c.roll):.2f} deg, "
            f"tilt {c.tilt_deg} deg ({c.inliers} inliers, rms {c.rms * 1000:.1f} mm) -> {out}, {image_path}"
        )
    return 0

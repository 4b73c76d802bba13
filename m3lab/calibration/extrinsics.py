"""A camera's pose on the floor (`T_world_camera`) from tags lying at surveyed floor positions.

The survey is a YAML list, one entry per tag, in the floor frame (metres, radians):

```yaml
- {id: 0, x: 0.0, y: 0.0, yaw: 0.0, size: 0.10}      # z (height of the tag's face) defaults to 0
- {id: 1, x: 1.2, y: 0.0, yaw: 1.5708, size: 0.10}
```
(`size` may be left out when the command is given `--tag-size`.) Every corner of every seen tag
goes into one PnP (`SOLVEPNP_SQPNP`, refined with `solvePnPRefineLM`). Each tag's residual is
reported twice: its corners' reprojection RMS in pixels, and the floor distance between its
surveyed centre and where the new calibration's plane intersection puts it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from m3lab.calibration.intrinsics import CalibrationRefused
from m3lab.config import load_config
from m3lab.drivers.overhead_cams.calibration_file import CameraCalibration
from m3lab.drivers.overhead_cams.pose import tag_floor_pose, wrap_angle
from m3lab.drivers.overhead_cams.tags import TagDetection, TagDetector, tag_corners_local
from m3lab.errors import ConfigError
from m3lab.schema.survey import SurveyFile

MIN_TAGS = 3


@dataclass(frozen=True)
class SurveyedTag:
    tag_id: int
    x: float
    y: float
    yaw: float
    size: float
    z: float = 0.0

    def T_world_tag(self) -> np.ndarray:
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.array([[c, -s, 0, self.x], [s, c, 0, self.y], [0, 0, 1, self.z], [0, 0, 0, 1.0]])

    def corners_world(self) -> np.ndarray:
        local = np.hstack([tag_corners_local(self.size), np.ones((4, 1))])
        return (local @ self.T_world_tag().T)[:, :3]


@dataclass(frozen=True)
class TagResidual:
    tag_id: int
    reprojection_rms_px: float
    floor_error_m: float
    yaw_error_rad: float


@dataclass(frozen=True)
class ExtrinsicsResult:
    calibration: CameraCalibration
    rms_px: float
    residuals: list[TagResidual]
    missing: list[int]  # surveyed but not seen
    unsurveyed: list[int]  # seen but not in the survey
    detections: list[TagDetection]

    def summary(self) -> dict:
        return {
            "rms_px": self.rms_px,
            "T_world_camera": self.calibration.require_pose().tolist(),
            "tags": {
                str(r.tag_id): {
                    "reprojection_rms_px": r.reprojection_rms_px,
                    "floor_error_m": r.floor_error_m,
                    "yaw_error_rad": r.yaw_error_rad,
                }
                for r in self.residuals
            },
            "missing": self.missing,
            "unsurveyed": self.unsurveyed,
        }


def load_survey(path: str | Path, default_size: float | None = None) -> list[SurveyedTag]:
    """Read the surveyed tag list; every problem names the file and the entry."""
    where = str(path)
    entries = load_config(path, SurveyFile, "tag survey")  # m3lab/schema/survey.py
    tags: list[SurveyedTag] = []
    for i, entry in enumerate(entries):
        at = f"{where}[{i}]"
        size = entry.size if entry.size is not None else default_size
        if size is None:
            raise ConfigError(f"{at}: missing key 'size' (or give --tag-size)")
        if not (math.isfinite(size) and size > 0):
            raise ConfigError(f"{at}.size: expected a positive edge length in metres, got {size}")
        if any(t.tag_id == entry.id for t in tags):
            raise ConfigError(f"{at}: tag {entry.id} is surveyed twice")
        tags.append(SurveyedTag(entry.id, entry.x, entry.y, entry.yaw, size, entry.z))
    _refuse_degenerate(tags, where)
    return tags


#: a pose whose corners reproject worse than this (RMS, px) is refused: the survey is wrong
MAX_EXTRINSICS_RMS_PX = 5.0
#: surveyed tag centres closer together than this are one point to the pose solver
MIN_SURVEY_SPREAD_M = 0.05


def _refuse_degenerate(tags: list[SurveyedTag], where: str) -> None:
    """Refuse a survey whose tags all sit on one point or one line: no camera pose follows from it
    (a survey with every tag at one point came out as a calibration with 588 px error)."""
    if len(tags) < 2:
        return
    centres = np.array([[t.x, t.y] for t in tags])
    spread = np.linalg.svd(centres - centres.mean(axis=0), compute_uv=False)
    if spread[0] < MIN_SURVEY_SPREAD_M:
        raise ConfigError(f"{where}: every surveyed tag is at one point (within {MIN_SURVEY_SPREAD_M} m): "
                          "no camera pose follows from it; survey each tag where it is")


def calibrate_extrinsics(
    image: np.ndarray,
    intrinsics: CameraCalibration,
    survey: Sequence[SurveyedTag],
    min_tags: int = MIN_TAGS,
    detector: TagDetector | None = None,
) -> ExtrinsicsResult:
    """Detect the surveyed tags in one image and solve for the camera's pose in the floor frame."""
    h, w = image.shape[:2]
    if (w, h) != tuple(intrinsics.image_size):
        raise ConfigError(f"the image is {w}x{h} but {intrinsics.source} is calibrated for {intrinsics.image_size[0]}x{intrinsics.image_size[1]}")
    by_id = {t.tag_id: t for t in survey}
    detections = (detector or TagDetector()).detect(image, intrinsics)
    used = [d for d in detections if d.tag_id in by_id]
    if len(used) < min_tags:
        raise CalibrationRefused(
            f"{len(used)} surveyed tag(s) seen ({sorted(d.tag_id for d in used)}); at least {min_tags} are needed"
        )
    world = np.vstack([by_id[d.tag_id].corners_world() for d in used])
    pixels = np.vstack([d.corners for d in used])
    K, dist = intrinsics.camera_matrix, intrinsics.dist_coeffs
    ok, rvec, tvec = cv2.solvePnP(world, pixels, K, dist, flags=cv2.SOLVEPNP_SQPNP)
    if not ok:
        raise CalibrationRefused("solvePnP found no camera pose for the surveyed tags")
    rvec, tvec = cv2.solvePnPRefineLM(world, pixels, K, dist, rvec, tvec)
    T_camera_world = np.eye(4)
    T_camera_world[:3, :3] = cv2.Rodrigues(rvec)[0]
    T_camera_world[:3, 3] = tvec.ravel()
    calibration = intrinsics.with_pose(np.linalg.inv(T_camera_world))
    reprojected = cv2.projectPoints(world, rvec, tvec, K, dist)[0].reshape(-1, 2)
    errors = np.linalg.norm(reprojected - pixels, axis=1).reshape(-1, 4)
    residuals = []
    for d, e in zip(used, errors):
        tag = by_id[d.tag_id]
        seen = tag_floor_pose(d, calibration, tag.size, tag.z)
        residuals.append(
            TagResidual(
                d.tag_id, float(np.sqrt(np.mean(e**2))), float(np.hypot(seen.x - tag.x, seen.y - tag.y)),
                float(wrap_angle(seen.yaw - tag.yaw)),
            )
        )
    rms_px = float(np.sqrt(np.mean(errors**2)))
    if not rms_px <= MAX_EXTRINSICS_RMS_PX:
        worst = max(residuals, key=lambda r: r.floor_error_m)
        raise CalibrationRefused(
            f"the pose leaves a reprojection RMS of {rms_px:.1f} px over {len(used)} tags (at most "
            f"{MAX_EXTRINSICS_RMS_PX:g}): the survey does not match the image (worst: tag {worst.tag_id}, "
            f"{worst.floor_error_m * 100:.1f} cm from its surveyed place); nothing written")
    seen_ids = {d.tag_id for d in detections}
    return ExtrinsicsResult(
        calibration,
        rms_px,
        residuals,
        sorted(set(by_id) - seen_ids),
        sorted(seen_ids - set(by_id)),
        used,
    )


def draw_extrinsics(result: ExtrinsicsResult, image: np.ndarray, survey: Sequence[SurveyedTag]) -> np.ndarray:
    """The seen tags (green), the surveyed tags reprojected (red) and each tag's residual."""
    canvas = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image.copy()
    calib = result.calibration
    T_camera_world = np.linalg.inv(calib.require_pose())
    rvec = cv2.Rodrigues(T_camera_world[:3, :3])[0]
    by_id = {t.tag_id: t for t in survey}
    residual = {r.tag_id: r for r in result.residuals}
    for d in result.detections:
        cv2.polylines(canvas, [np.round(d.corners).astype(np.int32)], True, (0, 200, 0), 1, cv2.LINE_AA)
        model = cv2.projectPoints(by_id[d.tag_id].corners_world().reshape(-1, 1, 3), rvec, T_camera_world[:3, 3], calib.camera_matrix, calib.dist_coeffs)[0]
        cv2.polylines(canvas, [np.round(model.reshape(-1, 2)).astype(np.int32)], True, (0, 0, 255), 1, cv2.LINE_AA)
        r = residual[d.tag_id]
        label = f"{d.tag_id}: {r.floor_error_m * 1000:.1f} mm {r.reprojection_rms_px:.2f} px"
        anchor = tuple(np.round(d.corners.min(axis=0) - [0, 6]).astype(int))
        cv2.putText(canvas, label, anchor, cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 255), 1, cv2.LINE_AA)
    cv2.putText(canvas, f"RMS {result.rms_px:.3f} px over {len(result.detections)} tags", (10, 25),
                cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 255), 2, cv2.LINE_AA)
    return canvas

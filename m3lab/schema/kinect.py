"""The Kinect's calibration file and its floor calibration file."""

from __future__ import annotations

from m3lab.schema.types import Finite, ImageSize, Matrix4, Negative, NonNegative, NonNegativeInt, Positive, Schema, Vector3


class DepthModelSpec(Schema):
    """z = 1 / (a * raw + b); a raw value beyond max_depth_m gives no reading."""

    a: Negative
    b: Positive
    max_depth_m: Positive | None = None


class IntrinsicsSpec(Schema):
    image_size: ImageSize
    fx: Positive
    fy: Positive
    cx: Finite
    cy: Finite


class IntrinsicsByMode(Schema):
    """One camera model per Kinect mode; a mode left out keeps its default."""

    depth: IntrinsicsSpec | None = None
    rgb: IntrinsicsSpec | None = None
    registered: IntrinsicsSpec | None = None


class KinectCalibrationFile(Schema):
    depth_model: DepthModelSpec | None = None
    intrinsics: IntrinsicsByMode | None = None


class PlaneSpec(Schema):
    normal: Vector3
    distance: Finite


class FloorBody(Schema):
    """What `m3lab kinect calibrate-floor` writes; the derived values are read back as written."""

    plane_optical: PlaneSpec
    tilt_deg: Finite | None = None
    inliers: NonNegativeInt = 0
    rms: NonNegative = 0.0
    frames: NonNegativeInt = 0
    source: str = ""
    height: Finite | None = None
    pitch: Finite | None = None
    roll: Finite | None = None
    pitch_deg: Finite | None = None
    roll_deg: Finite | None = None
    T_floor_camera: Matrix4 | None = None


class KinectFloorFile(Schema):
    kinect_floor: FloorBody

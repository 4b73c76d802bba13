"""A camera calibration file: intrinsics, distortion and (after extrinsics) the pose on the floor."""

from __future__ import annotations

from typing import Annotated

import msgspec

from m3lab.schema.types import Finite, ImageSize, Matrix3, Matrix4, Schema


class CameraCalibrationFile(Schema):
    image_size: ImageSize
    camera_matrix: Matrix3
    dist_coeffs: Annotated[list[Finite], msgspec.Meta(min_length=4, max_length=14,
                                                      description="OpenCV's 4, 5, 8, 12 or 14 coefficients")]
    T_world_camera: Matrix4 | None = None

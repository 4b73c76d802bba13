"""The lab file (`--lab FILE`): what the testbed has and where it is.

Sections are fields of `LabFile`; a part of the project that needs its own section (the robot
runtime's robots and devices, say) adds a field here, so the lab file stays one declaration and a
typo in any section is refused.
"""

from __future__ import annotations

from typing import Annotated

import msgspec

from m3lab.schema.types import Finite, Matrix4, Positive, Schema, Vector3


class CameraSpec(Schema):
    """An overhead camera: a V4L2 index, a URL, a video file or an image pattern, and its calibration file."""

    name: str
    device: int | str
    calibration: str
    focus: Finite | None = None
    exposure: Finite | None = None


class RobotSpec(Schema):
    """A robot seen by the overhead cameras through the AprilTag on its base."""

    id: str | int
    tag_id: Annotated[int, msgspec.Meta(ge=0, le=586, description="a tag36h11 id, 0..586")]
    tag_size: Positive
    tag_height: Finite
    T_base_tag: Matrix4


class FloorSpec(Schema):
    """Where the structure's origin is on the floor: x m, y m, yaw rad."""

    structure_pose: Vector3 = (0.0, 0.0, 0.0)


class MotionLimitsSpec(Schema):
    """Limits the drivers enforce on every motion command (m3lab.runtime.motion)."""

    wheel_speed_mps: Annotated[float, msgspec.Meta(gt=0.0, le=0.5, description="> 0, at most the Create's 0.5 m/s")] | None = None
    wheel_accel_mps2: Positive | None = None
    arm_speed_radps: Positive | None = None


class LabFile(Schema):
    cameras: Annotated[list[CameraSpec], msgspec.Meta(min_length=1)]
    robots: Annotated[list[RobotSpec], msgspec.Meta(min_length=1)]
    floor: FloorSpec
    allow_motion: bool = False
    motion_limits: MotionLimitsSpec | None = None

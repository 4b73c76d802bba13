"""The arm config (`m3lab arm --config FILE`): servos, joint limits, link lengths, the mount."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from m3lab.schema.types import Finite, Positive, PositiveInt, Schema, Vector2, Vector3


class JointSpec(Schema):
    """A servo-driven joint: servo = sign * q + offset_rad, q within limits_rad."""

    id: Annotated[int, msgspec.Meta(ge=0, le=253, description="a Dynamixel id, 0..253")]
    limits_rad: Vector2
    name: str | None = None
    sign: Literal[1, -1] = 1
    offset_rad: Finite = 0.0
    axis: Vector3 | None = None


class LinksSpec(Schema):
    shoulder_height: Positive
    upper_arm: Positive
    forearm: Positive
    tool: Positive


class MountSpec(Schema):
    """The arm's base frame on base_link."""

    xyz_m: Vector3
    rpy_rad: Vector3


class ArmFile(Schema):
    links_m: LinksSpec
    joints: Annotated[list[JointSpec], msgspec.Meta(min_length=5, max_length=5)]
    gripper: JointSpec
    baudrate: PositiveInt = 1_000_000
    moving_speed_rad_s: Positive | None = None
    measured: bool = False
    arm_to_base_link: MountSpec | None = None
    note: str = ""

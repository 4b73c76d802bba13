"""`views.json` of a patrol directory (`m3lab behave patrol --out DIR`, `m3lab inspect simulate`)."""

from __future__ import annotations

from typing import Literal

import msgspec

from m3lab.schema.types import Finite, NonNegativeInt, Schema, Vector3


class CapturedView(Schema):
    """A viewpoint visited; `depth` names the frame's .npy file (none: visited without a Kinect)."""

    believed_pose: Vector3
    index: NonNegativeInt | None = None
    depth: str | None = None
    depth_format: Literal["11bit", "mm", "registered"] = "11bit"
    tilt_deg: Finite | None = None


class ViewsFile(msgspec.Struct, frozen=True, kw_only=True):
    """The patrol's result with its `captured` views; the result's other keys are the patrol's report."""

    captured: list[CapturedView]

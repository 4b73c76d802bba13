"""A tag survey (`m3lab calibrate extrinsics --survey FILE`): tags measured on the floor."""

from __future__ import annotations

from typing import Annotated

import msgspec

from m3lab.schema.types import Finite, Positive, Schema


class SurveyedTagSpec(Schema):
    """A tag's centre (m), its yaw (rad), its height (m) and its black square's edge (m)."""

    id: Annotated[int, msgspec.Meta(ge=0, le=586, description="a tag36h11 id, 0..586")]
    x: Finite
    y: Finite
    yaw: Finite
    z: Finite = 0.0
    size: Positive | None = None


SurveyFile = Annotated[list[SurveyedTagSpec], msgspec.Meta(min_length=1)]

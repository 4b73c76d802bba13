"""The number types every schema uses: finite, and in range where the quantity has one.

A bare `float` field would let NaN and inf through (msgspec checks only the type); a test walks
every schema and refuses one.
"""

from __future__ import annotations

import sys
from typing import Annotated

import msgspec

_MAX = sys.float_info.max

#: any finite number (NaN fails both bounds, inf the upper or the lower)
Finite = Annotated[float, msgspec.Meta(ge=-_MAX, le=_MAX, description="a finite number")]
Positive = Annotated[float, msgspec.Meta(gt=0.0, le=_MAX, description="a finite number > 0")]
NonNegative = Annotated[float, msgspec.Meta(ge=0.0, le=_MAX, description="a finite number >= 0")]
Negative = Annotated[float, msgspec.Meta(ge=-_MAX, lt=0.0, description="a finite number < 0")]
Probability = Annotated[float, msgspec.Meta(ge=0.0, le=1.0, description="a probability in [0, 1]")]
PositiveInt = Annotated[int, msgspec.Meta(ge=1, description="a whole number >= 1")]
NonNegativeInt = Annotated[int, msgspec.Meta(ge=0, description="a whole number >= 0")]
Seed = Annotated[int, msgspec.Meta(ge=0, le=2**32 - 1, description="a seed in 0..2^32-1")]
BuildTimeS = Annotated[float, msgspec.Meta(gt=0.0, le=86_400.0, description="seconds, > 0 and at most a day")]
TileId = Annotated[int, msgspec.Meta(ge=0, le=2**31 - 1, description="a tile id >= 0")]

Vector2 = tuple[Finite, Finite]
Vector3 = tuple[Finite, Finite, Finite]
Row3 = Annotated[list[Finite], msgspec.Meta(min_length=3, max_length=3)]
Row4 = Annotated[list[Finite], msgspec.Meta(min_length=4, max_length=4)]
Matrix3 = Annotated[list[Row3], msgspec.Meta(min_length=3, max_length=3, description="a 3x3 matrix")]
Matrix4 = Annotated[list[Row4], msgspec.Meta(min_length=4, max_length=4, description="a 4x4 transform")]
ImageSize = tuple[PositiveInt, PositiveInt]


class Schema(msgspec.Struct, forbid_unknown_fields=True, frozen=True, kw_only=True):
    """A config section: unknown keys are refused (a typo is never silently ignored)."""

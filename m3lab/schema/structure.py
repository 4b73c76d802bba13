"""A structure file (`m3lab ... --structure FILE.yaml`): tiles, their types, extra constraints."""

from __future__ import annotations

from typing import Annotated

import msgspec

from m3lab.schema.types import BuildTimeS, Finite, Positive, Schema, TileId, Vector2, Vector3


class TileTypeSpec(Schema):
    """A tile type of the file's own: a convex footprint (m, in the tile's frame) and a height (m)."""

    footprint: Annotated[list[Vector2], msgspec.Meta(min_length=3, description="convex polygon, [x, y] m")]
    height: Positive


class TileSpec(Schema):
    """One tile: where its centre sits (m), its yaw (rad) and optionally its expected build time (s)."""

    id: TileId
    type: str
    position: Vector3
    yaw: Finite = 0.0
    build_time: BuildTimeS | None = None


class StructureFile(Schema):
    """The whole file; `notes` is free text on how the structure was derived."""

    tiles: Annotated[list[TileSpec], msgspec.Meta(min_length=1)]
    name: str | None = None
    notes: str = ""
    tile_types: dict[str, TileTypeSpec] = {}
    constraints: list[tuple[TileId, TileId]] = []
    prebuilt: list[TileId] = []
    exterior: list[TileId] | None = None

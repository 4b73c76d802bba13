"""What the world is made of: robots' bodies, parts caches and tiles (mutable; the World guards them)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from m3lab.structure.model import TileType
from m3lab.world.poses import Polygon, Pose2, compose, transform_polygon
from m3lab.world.snapshot import Box2, CacheSnapshot, RobotSnapshot, TileSnapshot

#: the Create's round body, 0.33 m across (its box is the snapshot's footprint; its outline a 16-gon)
CREATE_RADIUS_M = 0.165
CREATE_BOX = Box2(-CREATE_RADIUS_M, -CREATE_RADIUS_M, CREATE_RADIUS_M, CREATE_RADIUS_M)
_OUTLINE_SIDES = 16
ROBOT_HEIGHT_M = 0.45
#: a parts cache: a box on the floor, 0.3 m deep and wide, its top at the stock tile's bottom
CACHE_SIZE_M = (0.30, 0.30, 0.04)
#: the stock tile's grasp point behind the cache's front face (m3lab.behaviours.pickup's default)
CACHE_TILE_BEHIND_FACE_M = 0.04
#: the fingers hold a tile at its footprint's centroid, this far above its bottom face
GRASP_ABOVE_BOTTOM_M = 0.01


def box_polygon(box: Box2) -> Polygon:
    return ((box.x_min, box.y_min), (box.x_max, box.y_min), (box.x_max, box.y_max), (box.x_min, box.y_max))


@dataclass
class RobotBody:
    id: str
    role: str
    pose: Pose2
    tag_id: int = 0
    tag_size_m: float = 0.10
    tag_height_m: float = 0.42
    T_base_tag: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0),
                                                 (0.0, 0.0, 1.0, 0.42), (0.0, 0.0, 0.0, 1.0))
    footprint: Box2 = CREATE_BOX
    height_m: float = ROBOT_HEIGHT_M
    radius_m: float = CREATE_RADIUS_M   # the round body (what collides, and what lasers hit)

    def polygon(self, pose: Pose2 | None = None) -> Polygon:
        """The round body's outline on the floor (a 16-gon around the circle), at `pose` (default: where it is)."""
        r = self.radius_m / math.cos(math.pi / _OUTLINE_SIDES)  # the sides touch the circle
        outline = tuple((r * math.cos((k + 0.5) * 2 * math.pi / _OUTLINE_SIDES),
                         r * math.sin((k + 0.5) * 2 * math.pi / _OUTLINE_SIDES)) for k in range(_OUTLINE_SIDES))
        return transform_polygon(pose or self.pose, outline)

    def gap(self, other: RobotBody, pose: Pose2 | None = None) -> float:
        """The distance between the two round bodies (negative: they overlap), this one at `pose`."""
        x, y, _ = pose or self.pose
        return math.hypot(x - other.pose[0], y - other.pose[1]) - self.radius_m - other.radius_m

    def snapshot(self) -> RobotSnapshot:
        return RobotSnapshot(self.id, self.pose, self.role, self.tag_id, self.tag_size_m, self.footprint,
                             self.height_m, self.tag_height_m, self.T_base_tag)


@dataclass
class CacheBody:
    """A parts cache; `stock` tiles left (None: an operator keeps it stocked)."""

    id: str
    pose: Pose2
    tile_type: str
    stock: int | None = None
    size: tuple[float, float, float] = CACHE_SIZE_M
    drawn: bool = True              # False: a laser scene already draws it (a lone robot's test scene)
    tile_yaw: float = 0.0           # the stock tile's yaw relative to the cache (the lab file's `tile_yaw`)

    def polygon(self) -> Polygon:
        d, w, _ = self.size
        return transform_polygon(self.pose, box_polygon(Box2(-d / 2, -w / 2, d / 2, w / 2)))

    def spot(self) -> tuple[float, float, float]:
        """Where a stock tile's bottom-face centre sits: behind the front face, on the top."""
        x, y, _ = compose(self.pose, (self.size[0] / 2 - CACHE_TILE_BEHIND_FACE_M, 0.0, 0.0))
        return (x, y, self.size[2])

    def snapshot(self) -> CacheSnapshot:
        return CacheSnapshot(self.id, self.pose, self.tile_type, self.size)


@dataclass
class WorldTile:
    """A physical tile. `position` is the centre of its bottom face on the floor frame (m, z up)."""

    key: int                       # the world's handle for this piece of plastic
    type: TileType
    state: str                     # "cache", "held", "standing", "floor"
    position: tuple[float, float, float]
    yaw: float
    id: int | None = None          # the structure tile it is, once it stands where one is planned
    held_by: str | None = None
    cache: str | None = None
    grip: Pose2 | None = field(default=None, repr=False)  # held: the tile's (x, y, yaw) in the holder's base_link

    def polygon(self) -> Polygon:
        x, y, _ = self.position
        return transform_polygon((x, y, self.yaw), self.type.footprint)

    @property
    def top(self) -> float:
        return self.position[2] + self.type.height

    def grasp_point(self) -> tuple[float, float, float]:
        x, y, z = self.position
        return (x, y, z + GRASP_ABOVE_BOTTOM_M)

    def snapshot(self) -> TileSnapshot:
        xs = [p[0] for p in self.type.footprint]
        ys = [p[1] for p in self.type.footprint]
        x, y, z = self.position
        h = self.type.height
        return TileSnapshot(self.id, self.state, (x, y, z + h / 2), self.yaw, (max(xs) - min(xs), max(ys) - min(ys), h),  # type: ignore[arg-type]
                            self.type.name, self.type.footprint, self.held_by, self.cache)

    def radius(self) -> float:
        return max(math.hypot(px, py) for px, py in self.type.footprint)

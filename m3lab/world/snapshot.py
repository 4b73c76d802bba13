"""An immutable picture of the simulated lab's truth at one instant (`World.snapshot()`).

The renderers of the simulated sensors (overhead cameras, Kinect) and the live view read the
world only through this: plain frozen values, safe to hand to another thread while the world
moves on. Frames and units: the lab frame is the floor frame of the lab file (REP-103: x
forward, y left, z up, metres, radians); a robot's pose is its base_link on the floor.

This is a published interface (the sensors build on it): add fields with defaults, never
rename or remove one.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Literal

Pose2 = tuple[float, float, float]          # x m, y m, yaw rad on the floor
Vec3 = tuple[float, float, float]
Polygon = tuple[tuple[float, float], ...]   # counter-clockwise, metres
TileStateName = Literal["cache", "held", "standing", "floor"]
TILE_STATES: tuple[str, ...] = ("cache", "held", "standing", "floor")


@dataclass(frozen=True)
class Box2:
    """An axis-aligned box in a body's own frame (base_link for a robot), metres."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float


@dataclass(frozen=True)
class RobotSnapshot:
    """One robot: where its base_link is, what it is, and what the cameras and lasers see of it."""

    id: str
    pose: Pose2
    role: str                       # "assembly" or "scanning"
    tag_id: int
    tag_size_m: float
    footprint: Box2                 # the body's box on base_link (what other robots' lasers hit)
    height_m: float = 0.45          # the body's box is extruded from the floor to this height
    tag_height_m: float = 0.42      # the tag's plane above the floor
    T_base_tag: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0),
                                                 (0.0, 0.0, 1.0, 0.42), (0.0, 0.0, 0.0, 1.0))


@dataclass(frozen=True)
class TileSnapshot:
    """One tile: `id` is its structure tile id once it has one (placed at its planned pose, or
    planned and standing from the start), None for cache stock and for tiles placed nowhere planned."""

    id: int | None
    state: TileStateName
    centre: Vec3                    # the centre of its bounding prism (footprint centroid, mid-height), m
    yaw: float                      # rad, about z
    size: Vec3                      # the footprint's extent along the tile's own x and y, and its height, m
    type: str = ""                  # the tile type's name (m3lab.structure.tiletypes)
    footprint: Polygon = ()         # the footprint in the tile's own frame (origin at its centroid)
    held_by: str | None = None      # the robot whose gripper holds it (state "held")
    cache: str | None = None        # the cache it sits in (state "cache")


@dataclass(frozen=True)
class CacheSnapshot:
    """A parts cache: a box on the floor whose front face looks along the pose's yaw."""

    id: str
    pose: Pose2
    tile_type: str
    size: Vec3                      # along its own x (depth), y (width), and its height, m


@dataclass(frozen=True)
class WorldSnapshot:
    """The whole truth at `time_s` (the world's clock, seconds since it was built)."""

    time_s: float
    robots: Mapping[str, RobotSnapshot]
    tiles: tuple[TileSnapshot, ...]
    caches: tuple[CacheSnapshot, ...] = ()
    structure_pose: Pose2 = (0.0, 0.0, 0.0)
    structure_name: str = ""
    near_misses: tuple = field(default=())   # m3lab.world.events.NearMiss, in the order they happened

    def __post_init__(self) -> None:
        object.__setattr__(self, "robots", MappingProxyType(dict(self.robots)))

    def __reduce__(self):  # type: ignore[no-untyped-def]
        """Pickled as its fields (a mapping proxy is not picklable): it crosses to a renderer's process."""
        return (WorldSnapshot, (self.time_s, dict(self.robots), self.tiles, self.caches, self.structure_pose,
                                self.structure_name, self.near_misses))

    def tiles_in(self, state: TileStateName) -> tuple[TileSnapshot, ...]:
        return tuple(t for t in self.tiles if t.state == state)

    def standing_ids(self) -> frozenset[int]:
        """The structure tiles standing now (the truth the scanning robot's inspection is judged by)."""
        return frozenset(t.id for t in self.tiles if t.state == "standing" and t.id is not None)

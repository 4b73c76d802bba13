"""What happened in the world, as it happened: placements judged by the truth, near misses, collisions, take-aways
and the fallen tiles the operator picks up."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class NearMiss:
    """Two robots' bodies came within the safety distance (recorded once each time they close in)."""

    time_s: float
    robot_ids: tuple[str, str]
    gap_m: float


@dataclass(frozen=True)
class Collision:
    """A robot drove into another: the move was refused, its body stayed where it was (its wheels slip)."""

    time_s: float
    robot_ids: tuple[str, str]       # (the one that moved, the one it hit)


@dataclass(frozen=True)
class Release:
    """A tile let go by a robot and where it came to rest, judged by the truth."""

    time_s: float
    robot_id: str
    tile_id: int | None              # the structure tile it is (None: not at any planned place)
    state: str                       # "standing" or "floor"
    error_xy_m: float | None         # released pose against the planned one (a planned tile's)
    error_yaw_rad: float | None
    reason: str


@dataclass(frozen=True)
class TakenAway:
    time_s: float
    tile_id: int


@dataclass(frozen=True)
class Cleared:
    """The lab's operator picked a fallen tile off the floor (it lay there `after_s`)."""

    time_s: float
    tile_key: int
    position: tuple[float, float, float]
    after_s: float

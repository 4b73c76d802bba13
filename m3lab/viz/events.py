"""The one event stream that every view of a run is fed from.

The simulator, `m3lab team` and the lab runs each say what happens as these plain records; the
live view, the MCAP recording and the HTML report (m3lab.viz) read nothing else, so one run is
seen the same way in all three. Times are seconds on the run's clock (simulated time, or the
team's one wall clock); robots are named by their ids (strings, docs/conventions.md); poses are
metres and radians in the lab's world frame (REP-103: x forward, y left, z up).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Literal, Protocol, TypeAlias, get_args

import numpy as np

from m3lab.errors import ConfigError

TileStateName: TypeAlias = Literal["planned", "building", "standing", "missing", "fallen", "taken-away"]
TILE_STATES: tuple[str, ...] = get_args(TileStateName)
#: where a pose comes from: the world's truth (a simulator) or what the robot's team believes
PoseSource: TypeAlias = Literal["true", "estimated"]


@dataclass(frozen=True, slots=True)
class Pose2D:
    """A pose on the floor: x, y (m) and yaw (rad) in the world frame."""

    x_m: float
    y_m: float
    yaw_rad: float = 0.0


@dataclass(frozen=True, slots=True)
class RobotPose:
    """Where a robot is at `t`: by the truth, or as the robot's team estimates it."""

    t: float
    robot: str
    pose: Pose2D
    source: PoseSource = "true"


@dataclass(frozen=True, slots=True)
class TilePose:
    """A tile's place in the world frame: the centre of its bottom face (m) and its yaw (rad)."""

    x_m: float
    y_m: float
    z_m: float
    yaw_rad: float = 0.0


@dataclass(frozen=True, slots=True)
class TileChange:
    """Tile `tile` is in `state` from `t` on; `robot` is the robot concerned (the planned owner,
    the one building it, the one that placed it), `pose` where it is in the world frame (None:
    where the structure puts it)."""

    t: float
    tile: int
    state: TileStateName
    robot: str | None = None
    pose: TilePose | None = None

    def __post_init__(self) -> None:
        if self.state not in TILE_STATES:
            raise ConfigError(f"tile {self.tile}: state {self.state!r} is not one of {', '.join(TILE_STATES)}")


@dataclass(frozen=True, slots=True)
class Allocation:
    """Robot `robot` is to build `tiles`, in this order, from `t` on (the preplan at the start,
    an award or a trade later): the rows of the paper's Table 2."""

    t: float
    robot: str
    tiles: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class LaserScan:
    """One sweep of a robot's laser: ranges (m) at evenly spaced angles (rad, robot frame)."""

    t: float
    robot: str
    angles_rad: tuple[float, ...]
    ranges_m: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.angles_rad) != len(self.ranges_m) or not self.ranges_m:
            raise ConfigError(f"laser scan of robot {self.robot} at {self.t:.3f} s: {len(self.angles_rad)} angles "
                              f"for {len(self.ranges_m)} ranges (need the same number, at least one)")


@dataclass(frozen=True, slots=True, eq=False)
class Image:
    """A frame from a camera (`camera` names it: "overhead-1", "kinect"), `pixels` as numpy gives
    it: HxW uint8 (grey), HxWx3 uint8 (RGB), HxW uint16 (depth in mm) or float32 (depth in m).
    `robot` carries the camera when it rides on one (the scanning robot's Kinect)."""

    t: float
    camera: str
    pixels: np.ndarray
    robot: str | None = None

    def __post_init__(self) -> None:
        p = self.pixels
        ok = (p.ndim == 2 and p.dtype in (np.uint8, np.uint16, np.float32)) or (
            p.ndim == 3 and p.shape[2] == 3 and p.dtype == np.uint8)
        if not ok or p.size == 0:
            raise ConfigError(f"image from {self.camera} at {self.t:.3f} s: {p.dtype} of shape {p.shape}; need HxW "
                              "uint8, uint16 or float32, or HxWx3 uint8")


@dataclass(frozen=True, slots=True)
class RobotState:
    """What a robot is doing from `t` on: its behaviour's state ("idle", "to_cache", "placing",
    "patrol", "done", ...) and the tile it works on."""

    t: float
    robot: str
    behaviour: str
    tile: int | None = None


@dataclass(frozen=True, slots=True)
class RunMessage:
    """One record of the run log (m3lab.sim.runlog), as written: a delivery, a placement."""

    t: float
    record: dict = field(hash=False)


@dataclass(frozen=True, slots=True)
class BehaviourTransition:
    """A behaviour machine of robot `robot` went from `source` to `target` on `event`
    (m3lab.behaviours.base.TransitionLog's lines, with the robot and the run's clock). `source`
    "" says the machine started in `target` (m3lab.viz.behaviour_events), so its first state is
    timed too."""

    t: float
    robot: str
    machine: str
    event: str
    source: str
    target: str
    reason: str = ""


Event: TypeAlias = (RobotPose | TileChange | Allocation | LaserScan | Image | RobotState | RunMessage
                    | BehaviourTransition)
EVENT_TYPES: tuple[type, ...] = get_args(Event)


class EventSink(Protocol):
    """Anything that takes a run's events: the live view, a recording, a collection for the report."""

    def emit(self, event: Event) -> None: ...

    def close(self) -> None: ...


def check_time(event: Event) -> None:
    """A time that is not a finite, non-negative number of seconds is refused by name."""
    if not (isinstance(event.t, (int, float)) and math.isfinite(event.t) and event.t >= 0):
        raise ConfigError(f"{type(event).__name__} at t={event.t!r}: times are finite seconds from 0 on the run's clock")


class EventLog:
    """The events of a run, kept in memory in the order emitted: what the report reads."""

    def __init__(self, events: Iterable[Event] = ()) -> None:
        self.events: list[Event] = []
        for e in events:
            self.emit(e)

    def emit(self, event: Event) -> None:
        if not isinstance(event, EVENT_TYPES):
            raise ConfigError(f"{type(event).__name__}: not a run event (m3lab.viz.events)")
        check_time(event)
        self.events.append(event)

    def close(self) -> None:
        pass

    def of(self, kind: type) -> list:
        """The events of one type, by time (stable: equal times keep the order emitted)."""
        return sorted((e for e in self.events if isinstance(e, kind)), key=lambda e: e.t)

    def robots(self) -> list[str]:
        """Every robot id the events name, in order of first mention."""
        seen: dict[str, None] = {}
        for e in self.events:
            r = getattr(e, "robot", None)
            if r is not None:
                seen.setdefault(str(r), None)
        return list(seen)

    def end_time(self) -> float:
        return max((e.t for e in self.events), default=0.0)

    def __iter__(self) -> Iterator[Event]:
        return iter(self.events)

    def __len__(self) -> int:
        return len(self.events)


class Fanout:
    """One sink that hands every event to several (a recording and the report's log, say)."""

    def __init__(self, *sinks: EventSink) -> None:
        self.sinks = [s for s in sinks if s is not None]

    def emit(self, event: Event) -> None:
        for s in self.sinks:
            s.emit(event)

    def close(self) -> None:
        """Close every sink, even when one fails (the first failure is raised after)."""
        failure: BaseException | None = None
        for s in self.sinks:
            try:
                s.close()
            except BaseException as exc:  # noqa: BLE001 - closed the others first
                failure = failure or exc
        if failure is not None:
            raise failure

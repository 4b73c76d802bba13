"""A run log (`m3lab sim --log`, `m3lab team --log`): JSON lines, one object a line, tagged by `kind`.

Robot ids are strings (docs/conventions.md); a log written before that has integer robots from 0
(and -1 / -2 for the broadcasts), which `m3lab.sim.runlog` still reads. The `summary` line is the
run's result dict, whatever keys the version that wrote it had (every number finite: JSON has no
NaN). The settings keep keys this version does not know (a newer log): replay ignores them.
"""

from __future__ import annotations

from typing import Literal

import msgspec

from m3lab.schema.types import NonNegative, NonNegativeInt, Positive, PositiveInt, Probability, Seed, TileId

#: a robot as a log names it: a string id, or (a log before string ids) an index from 0
RobotRef = str | int


class Line(msgspec.Struct, forbid_unknown_fields=True, frozen=True, kw_only=True, tag_field="kind"):
    """One line of a run log."""


class MessageLine(Line, tag="message"):
    """A delivery, at `t` seconds (simulated, or wall time on the team's clock)."""

    t: NonNegative
    src: RobotRef
    dst: RobotRef
    type: int
    seq: NonNegativeInt
    data: list[int]


class PlacementLine(Line, tag="placement"):
    """A placement from start to end (s); `planned_owner` is the robot the preplan gave the tile to."""

    robot: RobotRef
    tile: TileId
    start: NonNegative
    end: NonNegative
    planned_owner: RobotRef
    left_no_tile: bool = False


class ZoneLine(Line, tag="zone"):
    """A lab robot got a zone it reserves (a cache, a face of the structure: m3lab.runtime.zones):
    it asked at `asked` and held it from `held` (s); it holds a face until its placement ends, and
    the scanning robot each face while its patrol passes it."""

    robot: RobotRef
    zone: str
    asked: NonNegative
    held: NonNegative


class ScanLine(Line, tag="scan"):
    """A scan of the scanning robot on a lab, from `start` to `end` (its findings). Its patrol
    held face zones from `faces_asked` (when it first asked for one) to `faces_freed` (when it
    freed the last); both absent: it held none (a log written before patrols took faces leg by
    leg held every face from `start` to `end`). Its patrol had its views at `views_taken`: a tile
    reported before then may be in its findings too."""

    robot: RobotRef
    tiles: list[TileId]
    start: NonNegative
    end: NonNegative
    faces_asked: NonNegative | None = None
    faces_freed: NonNegative | None = None
    views_taken: NonNegative | None = None


class HeadLine(Line, tag="run"):
    """The first line: the log's version, the m3lab that wrote it, and the settings of the run."""

    log_version: int
    settings: dict
    m3lab: str = ""


class CommonSettings(msgspec.Struct, frozen=True, kw_only=True):
    """Settings both runners record (`m3lab sim` and `m3lab team` options)."""

    structure: str
    robots: PositiveInt
    build_time: str
    seed: Seed
    method: str
    split: bool | None = None
    built_batch: PositiveInt | None = None
    no_trading: bool = False
    missed_placements: Probability = 0.0
    remove: str = ""
    scan_s: Positive = 1.0


class SimSettings(CommonSettings, frozen=True, kw_only=True):
    loss: Probability
    duplication: Probability
    latency: NonNegative
    jitter: NonNegative
    trigger: Literal["average", "max"]
    trigger_factor: NonNegative
    rto: Positive
    rto_max: Positive


class TeamSettings(CommonSettings, frozen=True, kw_only=True):
    runner: Literal["team"]
    speedup: Positive


class LabRobotIds(msgspec.Struct, forbid_unknown_fields=True, frozen=True, kw_only=True):
    """The lab file's robot ids, in the internal order: the assembly robots, then the scanning robot."""

    assembly: list[str]
    scanner: str


class LabSettings(msgspec.Struct, frozen=True, kw_only=True):
    """`m3lab run` on a lab (real, or the simulated one): robot processes over Zenoh, wall time
    on the operator's clock (seconds since it started the run; a resumed run goes on from where
    the log ended). Placements are what the robots performed; nothing is timed or drawn."""

    runner: Literal["lab"]
    structure: str
    robots: PositiveInt
    robot_ids: LabRobotIds
    method: str
    lab: str
    run_id: str
    error_correction: bool = True
    no_trading: bool = False
    split: bool | None = None
    built_batch: PositiveInt | None = None


#: the settings' schema of each runner (`runner` absent: the simulator)
SETTINGS_BY_RUNNER = {"team": TeamSettings, "lab": LabSettings}

#: the line kinds after the head (the summary is checked apart: it is a free result dict); zone and
#: scan lines come from lab runs (`m3lab run`), for the lab's own times (m3lab.runtime.demo_sim)
BodyLine = MessageLine | PlacementLine | ZoneLine | ScanLine
